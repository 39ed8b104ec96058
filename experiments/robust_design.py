"""Robust design study of the driving spring (issue 7) for the rigid and/or flexible system.

    python experiments/robust_design.py --system rigid --out experiments/output/robust
    python experiments/robust_design.py --system both --spec experiments/uncertainty_example.toml

For each system: a grid of designs x the spec's QMC samples (plus nominal runs) in one resumable sweep,
robust and nominal optima (RBF surrogates + NSGA-II + weighted choice), both re-simulated with fresh
samples, statistics convergence and first-order Sobol indices (jaxarray.uncertainty). Output per system in
OUT/<system>/ (comparison.md/.csv, convergence.*, sensitivity.*, summary.json, figures/); the sweeps
are kept in OUT/<system>/sweeps/ so an interrupted run resumes.

Budget (2 CPU cores): a rigid 6-s run costs ~5 s batched on an idle machine (~11 s with the machine
shared), a flexible 8-s run ~8-10 s. Defaults: rigid 4 x 4 designs x 16 samples + 16 nominal + 2 x 32
fresh + 2 (338 runs, 6 s horizon: T_l <= 3.5 s in range plus the 2-s impulse window); flexible
3 x 3 x 8 + 9 + 2 x 16 + 2 (115 runs, 8 s; ~20 min on an idle machine).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from jaxarray import Config, Params
from jaxarray.uncertainty import RobustSettings, load_spec, run_robust

DEFAULTS = {
    "rigid": {"grid": (4, 4), "n_samples": 16, "n_fresh": 32, "t_end": 6.0},
    "flexible": {"grid": (3, 3), "n_samples": 8, "n_fresh": 16, "t_end": 8.0},
}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--system", choices=("rigid", "flexible", "both"), default="rigid")
    ap.add_argument("--spec", default=str(Path(__file__).with_name("uncertainty_example.toml")))
    ap.add_argument("--out", default="experiments/output/robust")
    ap.add_argument("--grid", type=int, nargs=2, default=None, metavar=("N_K", "N_THETA"))
    ap.add_argument("--n-samples", type=int, default=None, help="QMC samples per grid design")
    ap.add_argument("--n-fresh", type=int, default=None, help="fresh samples for re-evaluating the optima")
    ap.add_argument("--t-end", type=float, default=None)
    ap.add_argument("--kappa", type=float, default=1.0, help="robust objective mean + kappa std")
    ap.add_argument("--p-min", type=float, default=0.9, help="chance constraint P(T_l in range) >= p_min")
    ap.add_argument("--chunk-size", type=int, default=None)
    a = ap.parse_args(argv)
    systems = ("rigid", "flexible") if a.system == "both" else (a.system,)
    for system in systems:
        d = DEFAULTS[system]
        spec = load_spec(a.spec)
        spec = spec.replace(n_samples=a.n_samples or d["n_samples"])
        n_fresh = a.n_fresh or d["n_fresh"]
        sizes = tuple(s for s in (4, 8, 16, 32, 64, 128) if s <= n_fresh)
        settings = RobustSettings(grid_shape=tuple(a.grid or d["grid"]), n_fresh=n_fresh, convergence_sizes=sizes,
                                  kappa=a.kappa, p_min=a.p_min)
        config = Config(system=system, t_end=a.t_end or d["t_end"])
        start = time.perf_counter()
        study = run_robust(spec, system, Path(a.out) / system, params=Params(), config=config, settings=settings,
                           chunk_size=a.chunk_size)
        r, n = study.robust.x, study.nominal.x
        print(f"{system}: robust optimum K = {r[0]:.4g} N m/rad, theta_r = {r[1]:.4g} pi; nominal optimum "
              f"K = {n[0]:.4g}, theta_r = {n[1]:.4g} pi ({time.perf_counter() - start:.0f} s; report in "
              f"{Path(a.out) / system})")


if __name__ == "__main__":
    main()
