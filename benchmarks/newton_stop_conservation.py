"""Why the contraction stopping rule (``Config.newton_stop="contraction"``) is not the default: the conservation
checks of ``tests/`` under each rule, at the same ``newton_stop_tol`` and at tighter ones.

The contraction rule stops a step once the distance to the solution estimated from the contraction rate,
eta |dq| (eta = theta / (1 - theta), for a step's first iteration the last measured eta, at least 0.01), is below
the tolerance, where the correction rule waits for the last correction itself. At the same tolerance the batch
runs fewer second iterations (``benchmarks/results/batch_iterations*.json``), but where eta is stale -- impacts,
after which the real contraction rate is not the one measured steps before -- a first correction up to 100 times
the tolerance is accepted. These cases measure what that does to the quantities the physics tests conserve:
- ``energy``: ``tests/test_integrator.py::test_energy_conserved_without_dissipation``: rigid panels, clearance
  joints, no dissipation, the attitude controller off, rho_inf 1, dt 1e-5 s, 1.5 s through both latches with
  impacts; the total energy's largest relative drift (the test's bound: 3e-4);
- ``chain3``: ``tests/test_system.py::test_chains_of_one_and_three_panels...``: three rigid panels, ideal joints,
  the attitude controller off, 1.4 s; the total angular momentum's largest value over the bodies' own momenta
  (the test runs at newton_stop_tol 1e-12; bound 8e-8).

    python benchmarks/newton_stop_conservation.py --out benchmarks/results/newton_stop_conservation.json
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
from machine import machine_info

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from helpers import LOSSLESS, chain_params, momentum_scale  # noqa: E402

import jaxarray as ja  # noqa: E402
from jaxarray.results import write_json  # noqa: E402

#: (rule, newton_stop_tol, relative change of K) per case; the first row of each is the configuration its test runs.
#: The impacts make the energy case chaotic: the rows with K moved by 1e-12 of itself give the spread that round-off
#: alone makes in its drift.
VARIANTS = {"energy": [("correction", 1e-9, 0.0), ("correction", 1e-9, 1e-12), ("correction", 1e-9, -1e-12),
                       ("contraction", 1e-9, 0.0), ("contraction", 1e-9, 1e-12), ("contraction", 1e-10, 0.0),
                       ("contraction", 1e-11, 0.0)],
            "chain3": [("correction", 1e-12, 0.0), ("contraction", 1e-12, 0.0), ("correction", 1e-9, 0.0),
                       ("contraction", 1e-9, 0.0)]}


def energy_case(rule: str, tol: float, dk: float) -> dict:
    params = ja.Params().replace(**LOSSLESS)
    config = ja.Config(system="rigid", t_end=1.5, dt=1e-5, rho_inf=1.0, newton_stop=rule, newton_stop_tol=tol)
    r = ja.simulate(params, ja.Design(0.5 * (1 + dk), 2.5 * math.pi), config)
    energy = np.asarray(r.energy)
    return {"drift": float(np.max(np.abs(energy - energy[0])) / energy[0]), "failed": bool(r.failed),
            "newton_iterations": float(r.newton_iterations)}


def chain_case(rule: str, tol: float, dk: float) -> dict:
    params = chain_params(3)
    config = ja.Config(system="rigid", joints="ideal", n_panels=3, t_end=1.4, newton_stop=rule, newton_stop_tol=tol)
    r = ja.simulate(params, ja.Design(0.3 * (1 + dk), 1.5 * math.pi), config)
    drift = np.max(np.abs(np.asarray(r.angular_momentum))) / momentum_scale(config, r.t, r.q, params)
    return {"drift": float(drift), "failed": bool(r.failed), "newton_iterations": float(r.newton_iterations)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=None, help="write the table as JSON")
    args = ap.parse_args()
    machine = machine_info()
    cases = {}
    for case, run in (("energy", energy_case), ("chain3", chain_case)):
        rows = []
        for rule, tol, dk in VARIANTS[case]:
            t0 = time.perf_counter()
            row = {"newton_stop": rule, "newton_stop_tol": tol, "stiffness_change": dk, **run(rule, tol, dk),
                   "wall_s": time.perf_counter() - t0}
            print(case, row, flush=True)
            rows.append(row)
        cases[case] = rows
    if args.out:
        write_json(args.out, {"machine": machine, "cases": cases})


if __name__ == "__main__":
    main()
