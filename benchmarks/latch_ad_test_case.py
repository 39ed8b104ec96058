"""What ``tests/test_sensitivity.py::test_flexible_latch_time_ad_against_central_differences`` measures, written to
a results file: the same computation (the default system's preset, lock angles 0.05 pi and 0.1 pi, (K, theta_r) =
(0.3, 1.5 pi), ``sensitivity_map`` over K0 and K0 (1 +- 1e-6), K0 (1 +- 1e-3) in one vmapped call), for both
joint models, under XLA's default CPU code generator and under the classic one the test suite sets
(``tests/conftest.py``): |AD - FD| / |FD| at the two steps, against which the test's bounds are set.

    python benchmarks/latch_ad_test_case.py --out benchmarks/results/latch_ad_test_case.json   # ~4 min on 2 cores

Each setting runs in its own process (XLA reads its flags once).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

from machine import machine_info

from jaxarray.results import write_json

ROOT = Path(__file__).resolve().parents[1]
#: (joints, t_end [s]) of the test's parametrization.
CASES = (("ideal", 0.8), ("clearance", 0.76))
#: setting -> the code-generator flag, which replaces any the caller's XLA_FLAGS set (the rest of them are kept).
SETTINGS = {"XLA's default code generator": "--xla_cpu_use_fusion_emitters=true",
            "classic code generator (tests/conftest.py)": "--xla_cpu_use_fusion_emitters=false"}

_CHILD = """
import json, math, sys
import numpy as np
import jaxarray as ja
from jaxarray.sensitivity import sensitivity_map
joints, t_end = sys.argv[1], float(sys.argv[2])
k0, theta = 0.3, 1.5 * math.pi
params = ja.Params(lock_angle=(0.05 * math.pi, 0.1 * math.pi))
config = ja.Config(system="flexible", joints=joints, t_end=t_end)
m = sensitivity_map(params, config, [k0 * (1 + s) for s in (0.0, 1e-6, -1e-6, 1e-3, -1e-3)], [theta],
                    wrt=("stiffness",))
latch = np.asarray(m.values[:, 0, 0])
ad = float(m.jacobian[0, 0, 0, 0])
tight = (latch[1] - latch[2]) / (2e-6 * k0)
wide = (latch[3] - latch[4]) / (2e-3 * k0)
print(json.dumps(dict(joints=joints, t_end=t_end, latch_time=float(latch[0]), ad=ad, fd_1e6=tight, fd_1e3=wide,
                      rel_1e6=abs(ad - tight) / abs(tight), rel_1e3=abs(ad - wide) / abs(wide))))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "latch_ad_test_case.json")
    args = ap.parse_args()
    caller = " ".join(f for f in os.environ.get("XLA_FLAGS", "").split()
                      if not f.startswith("--xla_cpu_use_fusion_emitters="))
    rows = []
    for label, flag in SETTINGS.items():
        env = dict(os.environ, PYTHONPATH=str(ROOT), XLA_FLAGS=f"{caller} {flag}".strip())
        for joints, t_end in CASES:
            out = subprocess.run([sys.executable, "-c", _CHILD, joints, str(t_end)], env=env, check=True,
                                 capture_output=True, text=True).stdout
            rows.append(dict(setting=label, **json.loads(out.strip().splitlines()[-1])))
            print(rows[-1], flush=True)
    write_json(args.out, dict(benchmark="latch_ad_test_case", machine=machine_info(), rows=rows))
    print("->", args.out)


if __name__ == "__main__":
    main()
