"""The measured values behind the README's verification table, regenerated (issue 12's "claims backed").

Each entry is the quantity a test in ``tests/`` asserts against its reference, at the test's own case:
- the integrator's observed orders (rigid, ideal joints, 0.2 s, dt 4e-3 ... 5e-4, against diffrax Dopri8; Newton to
  1e-12 m as in the test, and at the default stop);
- the stiff-panel limit, E x 10, x 100, x 1000 against rigid panels (ideal joints, 0.5 s);
- the default system (flexible panels, clearance joints): E x 1000 against rigid panels through the
  first impacts, and its energy and angular momentum with rho_inf = 1, the attitude controller off and no
  dissipation (friction off: drift at three time steps; friction on: energy never rises beyond that drift; the
  angular momentum over the bodies' own, ``kinematics.body_angular_momenta_series``), one run at a time;
- chains of 1 and 3 rigid panels with ideal joints, the attitude controller off: latch times and the angular
  momentum's drift (Newton to 1e-12 m, and at the default 1e-9 m).

    python benchmarks/verification_numbers.py --out benchmarks/results/verification.json
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import jax
import numpy as np
from machine import machine_info

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from helpers import LOSSLESS, chain_params, momentum_scale  # noqa: E402

import jaxarray as ja  # noqa: E402
from jaxarray.results import write_json  # noqa: E402
from jaxarray.simulate import simulate_unchecked  # noqa: E402

DESIGN = ja.Design(0.3, 1.5 * math.pi)
#: The default system through its first impacts (journals start centred; the springs drive them into the
#: bearings within milliseconds) and well before latching.
FIRST_IMPACTS = 0.1


def integrator_orders() -> dict:
    """Observed orders with Newton to 1e-12 m (the test's case), and at the default stop 1e-9 m for comparison."""
    from helpers import dopri8_hinge_angles

    params = ja.Params()
    dts = (4e-3, 2e-3, 1e-3, 5e-4)
    out = {"dt": dts}
    for label, tol in (("newton_stop_tol_1e-12", 1e-12), ("default_newton_stop", ja.Config().newton_stop_tol)):
        base = ja.Config(system="rigid", joints="ideal", t_end=0.2, output_interval=0.02, newton_stop_tol=tol)
        ref = dopri8_hinge_angles(base, params, DESIGN, 0.2)
        errors = [float(np.max(np.abs(np.asarray(ja.simulate(params, DESIGN, base.replace(dt=dt)).theta[-1]) - ref)))
                  for dt in dts]
        out[label] = {"newton_stop_tol": tol, "error_rad": errors,
                      "orders": np.log2(np.array(errors[:-1]) / np.array(errors[1:])).tolist()}
    return out


def stiff_panels() -> dict:
    config = ja.Config(system="rigid", joints="ideal", t_end=0.5, dt=2e-5)
    rigid = ja.simulate(ja.Params(), DESIGN, config)
    moduli = [4e9, 4e10, 4e11, 4e12]
    r = jax.vmap(lambda e: simulate_unchecked(ja.Params().replace(panel_modulus=e), DESIGN,
                                              config.replace(system="flexible")))(np.array(moduli))
    err = np.max(np.abs(np.asarray(r.theta) - np.asarray(rigid.theta)[None]), axis=(1, 2))
    return {"panel_modulus": moduli, "max_theta_error_rad": err.tolist()}


def default_system_against_rigid() -> dict:
    """Flexible panels with E x 1000 against rigid panels, both with clearance joints and friction."""
    config = ja.Config(system="rigid", t_end=FIRST_IMPACTS, dt=2e-5, output_interval=1e-4)
    params = ja.Params()
    rigid = ja.simulate(params, DESIGN, config)
    stiff = ja.simulate(params.replace(panel_modulus=4e12), DESIGN, config.replace(system="flexible"))
    default = ja.simulate(params, DESIGN, config.replace(system="flexible"))
    out = {"t_end_s": FIRST_IMPACTS}
    for name, r in (("E_x1000", stiff), ("E_default", default)):
        out[name] = {"max_theta_error_rad": float(np.max(np.abs(np.asarray(r.theta) - np.asarray(rigid.theta)))),
                     "F_max_N": float(np.max(r.contact_force_peak)),
                     "impulse_Ns": np.asarray(r.impulse[-1]).tolist()}
    out["rigid"] = {"F_max_N": float(np.max(rigid.contact_force_peak)),
                    "max_theta_rad": float(np.max(np.abs(np.asarray(rigid.theta)))),
                    "impulse_Ns": np.asarray(rigid.impulse[-1]).tolist()}
    return out


def default_system_energy() -> dict:
    out = {"t_end_s": FIRST_IMPACTS}
    for dt in (2e-5, 1e-5, 5e-6):
        config = ja.Config(system="flexible", t_end=FIRST_IMPACTS, dt=dt, rho_inf=1.0, output_interval=1e-4)
        for label, params in (("friction_off", ja.Params().replace(**LOSSLESS)),
                              ("friction_on", ja.Params().replace(**(LOSSLESS | {"friction": 0.1})))):
            r = ja.simulate(params, DESIGN, config)
            e = np.asarray(r.energy)
            out[f"{label}_dt{dt:g}"] = {"failed": bool(r.failed), "drift": float(np.max(np.abs(e - e[0])) / e[0]),
                                        "max_rise": float(np.max(np.maximum.accumulate(e[::-1])[::-1] - e) / e[0]),
                                        "loss": float((e[0] - e[-1]) / e[0]),
                                        "angular_momentum_drift": _momentum_drift(config, r, params)}
    return out


def _momentum_drift(config: ja.Config, r, params: ja.Params) -> float:
    """max |total angular momentum| over the bodies' own (helpers.momentum_scale, as tests/test_system.py)."""
    return float(np.max(np.abs(np.asarray(r.angular_momentum))) / momentum_scale(config, r.t, r.q, params))


def chains() -> dict:
    """Chains of 1 and 3 rigid panels, ideal joints, the attitude controller off (tests/test_system.py's case)."""
    out = {}
    for n, t_end in ((1, 0.8), (3, 1.4)):
        params = chain_params(n)
        for tol in (1e-12, 1e-9):
            config = ja.Config(system="rigid", joints="ideal", n_panels=n, t_end=t_end, newton_stop_tol=tol)
            r = ja.simulate(params, DESIGN, config)
            out[f"panels{n}_tol{tol:g}"] = {"failed": bool(r.failed), "latch_time": np.asarray(r.latch_time).tolist(),
                                           "angular_momentum_drift": _momentum_drift(config, r, params)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="benchmarks/results/verification.json")
    ap.add_argument("--only", nargs="*", default=None, help="run only these parts")
    args = ap.parse_args()
    parts = {"integrator_orders": integrator_orders, "stiff_panels": stiff_panels,
             "default_system_against_rigid": default_system_against_rigid,
             "default_system_energy": default_system_energy, "chains": chains}
    path = Path(args.out)
    results = json.loads(path.read_text()) if path.exists() else {}
    for name, fn in parts.items():
        if args.only and name not in args.only:
            continue
        start = time.perf_counter()
        results[name] = fn() | {"wall_s": time.perf_counter() - start, "machine": machine_info()}
        print(name, json.dumps(results[name]), flush=True)
        write_json(path, results)


if __name__ == "__main__":
    main()
