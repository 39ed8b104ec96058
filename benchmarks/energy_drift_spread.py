"""The round-off spread of the lossless energy drift that ``tests/test_integrator.py::
test_energy_conserved_without_dissipation`` bounds, under both of XLA's CPU code generators.

The case: rigid panels, clearance joints, no damping, friction, control or restitution loss, rho_inf 1, dt 1e-5 s
(the test's; also 2e-5 s, the contact step), 1.5 s through both latches with impacts. The impacts make the run
chaotic, so its largest relative energy drift moves with round-off: each row runs the test's own program
(``simulate``, one design) with K changed by a relative ``dk`` (0 is the test's design). The test's bound must hold
over this spread under the tests' classic generator and XLA's default one (the README says the suite passes under
both). Also the default dissipation with friction off (so with the contact damping) in the same program: it fails
Newton, which is why the test's dissipative counterpart takes restitution 1 (``rho_inf_dissipation.json`` has the
joints' dissipation case by case).

    python benchmarks/energy_drift_spread.py --out benchmarks/results/energy_drift_spread.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
from pathlib import Path

#: Relative changes of K: the spread's samples (0 first: the test's design).
PERTURBATIONS = (0.0, 1e-12, -1e-12, 1e-11, -1e-11, 1e-10, -1e-10, 1e-9)
#: Time steps [s]: the test's, and the contact step of the model's default.
DTS = (1e-5, 2e-5)
GENERATORS = {"classic (the tests')": "--xla_cpu_use_fusion_emitters=false",
              "default (fusion emitters)": "--xla_cpu_use_fusion_emitters=true"}


def run_one_generator() -> dict:
    """Every row under the XLA_FLAGS this process started with, at the test's step and at the contact step."""
    import numpy as np
    from machine import machine_info

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from helpers import LOSSLESS

    import jaxarray as ja

    info = machine_info()
    out = {"machine": info}
    for dt in DTS:
        config = ja.Config(system="rigid", t_end=1.5, dt=dt, rho_inf=1.0)
        rows = []
        for dk in PERTURBATIONS:
            r = ja.simulate(ja.Params().replace(**LOSSLESS), ja.Design(0.5 * (1 + dk), 2.5 * math.pi), config)
            e = np.asarray(r.energy)
            rows.append({"dk": dk, "drift": float(np.max(np.abs(e - e[0])) / e[0]), "failed": bool(r.failed),
                         "latched": bool(np.all(np.isfinite(np.asarray(r.latch_time))))})
        out[f"dt{dt:g}"] = {"rows": rows, "drift_max": max(x["drift"] for x in rows),
                            "drift_min": min(x["drift"] for x in rows), "test_design_drift": rows[0]["drift"]}
    config = ja.Config(system="rigid", t_end=1.5, dt=DTS[0], rho_inf=1.0)
    lossy = ja.simulate(ja.Params().replace(friction=0.0), ja.Design(0.5, 2.5 * math.pi), config)
    out["contact_damping"] = {"failed": bool(lossy.failed), "failure_time": float(lossy.failure_time)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, help="results JSON (default: print only)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(run_one_generator()))
        return
    here = Path(__file__).resolve().parent
    out = {"about": __doc__.splitlines()[0], "case": "rigid, clearance, lossless, rho_inf 1, 1.5 s, "
           "K = 0.5 (1 + dk), theta_r = 2.5 pi; the test runs dt 1e-5 s", "generators": {}}
    for name, flag in GENERATORS.items():
        env = dict(os.environ, XLA_FLAGS=flag)
        proc = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--child"], env=env, cwd=here,
                              capture_output=True, text=True, check=True)
        res = json.loads(proc.stdout.strip().splitlines()[-1])
        out["generators"][name] = res
        for dt in DTS:
            row = res[f"dt{dt:g}"]
            print(f"{name}, dt {dt:g} s: drift {row['drift_min']:.3g}-{row['drift_max']:.3g} "
                  f"(test design {row['test_design_drift']:.3g})", flush=True)
        print(f"{name}: the default dissipation but friction at rho_inf 1: failed {res['contact_damping']['failed']} "
              f"at {res['contact_damping']['failure_time']:.4g} s", flush=True)
    if args.out:
        from jaxarray.results import write_json

        write_json(args.out, out)


if __name__ == "__main__":
    main()
