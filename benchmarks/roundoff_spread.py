"""Round-off of the chaotic clearance-joint indices between compiled programs, against their round-off spread.

The four designs of ``tests/test_sweep.py`` (rigid panels, clearance joints, 1.2 s): a sweep in chunks of 2
against separate ``simulate`` calls, and the spread of each index over runs with K scaled by ``1 + e``
(``tests/helpers.py``'s ROUNDOFF_PERTURBATIONS), under XLA's default CPU code generator and its classic one
(``--xla_cpu_use_fusion_emitters=false``, the tests' choice), each in a subprocess. Per index and design: the
relative difference, the relative spread and their ratio (the tests allow 3).

    python benchmarks/roundoff_spread.py      # ~2 min on 2 cores -> benchmarks/results/roundoff_spread.json
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "roundoff_spread.json"
GENERATORS = {"default (fusion emitters)": "--xla_cpu_use_fusion_emitters=true",
              "classic (the tests')": "--xla_cpu_use_fusion_emitters=false"}
INDICES = ("max_contact_force", "impulse_sum", "max_lock_torque")

_CHILD = """
import json, sys
import numpy as np
sys.path[:0] = [sys.argv[1] + "/tests", sys.argv[1] + "/benchmarks"]
from machine import machine_info
import test_sweep as T
from helpers import roundoff_spread, separate_runs
from jaxarray.sweeps import sweep
batched = sweep(T.PARAMS, T.DESIGNS, T.CONFIGS["rigid"], chunk_size=2, progress=False).indices
separate = separate_runs(T.PARAMS, T.DESIGNS, T.CONFIGS["rigid"])
spread = roundoff_spread(T.PARAMS, T.DESIGNS, T.CONFIGS["rigid"], chunk_size=2)
out = {"machine": machine_info()}
for name in sys.argv[2].split(","):
    a, b, s = (np.asarray(x[name], float) for x in (batched, separate, spread))
    out[name] = {"relative_difference": np.abs(a - b) / np.abs(b), "relative_spread": s / np.abs(b),
                 "difference_over_spread": np.abs(a - b) / np.where(s > 0, s, np.nan)}
    out[name] = {k: [None if v != v else float(v) for v in arr] for k, arr in out[name].items()}
print(json.dumps(out))
"""


def main() -> None:
    report = {"about": __doc__.splitlines()[0], "designs": "tests/test_sweep.py DESIGNS (2 x 2 grid)",
              "config": "rigid, clearance joints, t_end 1.2 s", "generators": {}}
    for label, flag in GENERATORS.items():
        env = dict(os.environ, XLA_FLAGS=flag)
        proc = subprocess.run([sys.executable, "-c", _CHILD, str(ROOT), ",".join(INDICES)], env=env,
                              capture_output=True, text=True, check=True)
        report["generators"][label] = json.loads(proc.stdout.strip().splitlines()[-1])
        worst = max(v for name in INDICES for v in report["generators"][label][name]["difference_over_spread"]
                    if v is not None)
        report["generators"][label]["largest_difference_over_spread"] = worst
        print(f"{label}: largest difference / spread = {worst:.2f}")
    OUT.write_text(json.dumps(report, indent=1))
    print("wrote", OUT)


if __name__ == "__main__":
    main()
