"""Surrogate error analysis on designs not used for fitting (seed Figs 11, 17 analogs; MODEL.md §5).

For each system, simulates (resumably) a 9 x 9 grid over the seed's box and 16 scrambled-Sobol designs
inside it, then fits one RBF surrogate per index

- to the 5 x 5 sub-grid of the 9 x 9 grid (the seed's 25 samples), tested on the other 56 grid designs
  (the cell centres and edge midpoints: the hardest places for an interpolant) and on the 16 Sobol ones;
- to all 81 grid designs, tested on the 16 Sobol designs (does a 9 x 9 sample reach 5 %?).

Errors are |s(x) - y| / |y| at the test designs. Writes ``REPORT/surrogate_errors.{md,json}`` and the
figures ``REPORT/figures/surrogate_errors_{system}.png``.

    python experiments/surrogate_error.py --out experiments/output/surrogate --report docs/surrogate
    python experiments/surrogate_error.py --out /tmp/s --report /tmp/s --grid 5 --fresh 4 --t-end 5  # quick
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from scipy.stats import qmc

import jaxarray as ja
from jaxarray.indices import INDEX_NAMES
from jaxarray.plots import plot_surrogate_errors
from jaxarray.results import jsonable
from jaxarray.surrogate import design_inputs, fit_rbf, relative_errors

SYSTEMS = ("flexible", "rigid")
K_RANGE = (0.1, 0.5)
THETA_RANGE = (0.5 * math.pi, 2.5 * math.pi)


def run(system: str, out: Path, grid: int, fresh: int, t_end: float) -> tuple[ja.SweepResult, ja.SweepResult]:
    """The grid sweep and the Sobol sweep of one system (stored under ``out``; resumed when present)."""
    params = ja.Params()
    config = ja.Config(system=system, t_end=t_end)
    designs = ja.design_grid(K_RANGE, THETA_RANGE, (grid, grid))
    g = ja.sweep(params, designs, config, out=out / f"grid{grid}_{system}", resume=True, series=False,
                 grid_shape=(grid, grid), chunk_size=25 if system == "flexible" else 27)
    u = qmc.Sobol(2, scramble=True, seed=2022).random(fresh)
    d = ja.Design(stiffness=K_RANGE[0] + (K_RANGE[1] - K_RANGE[0]) * u[:, 0],
                  residual_preload=THETA_RANGE[0] + (THETA_RANGE[1] - THETA_RANGE[0]) * u[:, 1])
    f = ja.sweep(params, d, config, out=out / f"fresh_{system}", resume=True, series=False, chunk_size=fresh)
    return g, f


def _stats(e: np.ndarray) -> dict[str, float | int]:
    ok = np.isfinite(e)
    return {"median": float(np.median(e[ok])) if ok.any() else None,
            "max": float(np.max(e[ok])) if ok.any() else None, "n": int(ok.sum())}


def analyse(g: ja.SweepResult, f: ja.SweepResult, grid: int) -> dict:
    """Errors of the 5 x 5 and full-grid surrogates on the held-out designs (see module doc)."""
    x = design_inputs(g)
    lower, upper = x.min(0), x.max(0)
    step = (grid - 1) // 4
    idx = np.arange(grid * grid).reshape(grid, grid)
    sub = idx[::step, ::step].ravel() if (grid - 1) % 4 == 0 else idx.ravel()
    rest = np.setdiff1d(idx.ravel(), sub)
    xf = design_inputs(f)
    out: dict = {}
    for name in INDEX_NAMES:
        y = np.asarray(g.indices[name], float)
        yf = np.asarray(f.indices[name], float)
        s5 = fit_rbf(x[sub], y[sub], lower=lower, upper=upper, name=name)
        sg = fit_rbf(x, y, lower=lower, upper=upper, name=name)
        out[name] = {
            "5x5_on_grid": relative_errors(s5, x[rest], y[rest]) if rest.size else np.zeros(0),
            "5x5_on_fresh": relative_errors(s5, xf, yf),
            f"{grid}x{grid}_on_fresh": relative_errors(sg, xf, yf),
            "width_5x5": float(s5.width), f"width_{grid}x{grid}": float(sg.width),
        }
    return out


def markdown(results: dict, grid: int) -> str:
    lines = ["# Surrogate errors on designs not used for fitting", "",
             "Relative error |s - y| / |y| of the RBF surrogate at held-out simulated designs (median / max). "
             f"'5×5 → grid': the seed's 25 samples, tested on the other {grid * grid - 25} designs of the "
             f"{grid}×{grid} grid; '→ Sobol': tested on the scrambled-Sobol designs. The seed accepts 15 %.", ""]
    cases = ["5x5_on_grid", "5x5_on_fresh", f"{grid}x{grid}_on_fresh"]
    head = {"5x5_on_grid": "5×5 → grid", "5x5_on_fresh": "5×5 → Sobol",
            f"{grid}x{grid}_on_fresh": f"{grid}×{grid} → Sobol"}
    for system, res in results.items():
        lines += [f"## {system} system", "", "| index | " + " | ".join(head[c] for c in cases) + " |",
                  "|---" * (len(cases) + 1) + "|"]
        for name in INDEX_NAMES:
            cells = []
            for c in cases:
                s = res[name][c]
                cells.append("–" if s["median"] is None else f"{100 * s['median']:.2f} % / {100 * s['max']:.2f} %")
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="experiments/output/surrogate", help="folder for the sweeps")
    ap.add_argument("--report", default="docs/surrogate", help="folder for the tables and figures")
    ap.add_argument("--grid", type=int, default=9, help="grid size N (N x N; 4k + 1 holds the 5 x 5)")
    ap.add_argument("--fresh", type=int, default=16, help="number of Sobol test designs (a power of 2)")
    ap.add_argument("--t-end", type=float, default=8.0, help="simulated time [s]")
    ap.add_argument("--systems", default="flexible,rigid", help="comma-separated systems (default: both)")
    args = ap.parse_args(argv)
    out, report = Path(args.out), Path(args.report)
    results, figures = {}, []
    for system in args.systems.split(","):
        g, f = run(system, out, args.grid, args.fresh, args.t_end)
        errs = analyse(g, f, args.grid)
        cases = ("5x5_on_grid", "5x5_on_fresh", f"{args.grid}x{args.grid}_on_fresh")
        results[system] = {n: {c: _stats(errs[n][c]) for c in cases} | {k: v for k, v in errs[n].items()
                                                                          if k.startswith("width")}
                           for n in INDEX_NAMES}
        labels = {"5×5 → grid": {n: errs[n]["5x5_on_grid"] for n in INDEX_NAMES},
                  "5×5 → Sobol": {n: errs[n]["5x5_on_fresh"] for n in INDEX_NAMES},
                  f"{args.grid}×{args.grid} → Sobol": {n: errs[n][cases[2]] for n in INDEX_NAMES}}
        figures += plot_surrogate_errors(labels, report / "figures", stem=f"surrogate_errors_{system}",
                                         title=f"surrogate errors on held-out designs, {system} system")
    report.mkdir(parents=True, exist_ok=True)
    (report / "surrogate_errors.json").write_text(json.dumps(jsonable(results), indent=1))
    (report / "surrogate_errors.md").write_text(markdown(results, args.grid))
    print(markdown(results, args.grid))
    for p in figures:
        print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
