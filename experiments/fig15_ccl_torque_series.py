"""Fig. 15 analog: cable-loop (CCL) torques for the grid's residual preloads at K = 0.1 and
0.2 N m/rad, both systems.

Part of the study run by ``jaxarray reproduce`` (library: :mod:`jaxarray.study`); the stages it needs
are computed in ``--out`` (or reused from an earlier run there) and the file paths printed.

    python experiments/fig15_ccl_torque_series.py --out experiments/output/study   # the seed's settings
    python experiments/fig15_ccl_torque_series.py --out /tmp/study-quick --quick    # coarse preview
"""

from jaxarray.study import run_artifact

if __name__ == "__main__":
    raise SystemExit(run_artifact("fig15"))
