"""Table 3 analog: the rigid-flexible system's optimum (surrogate vs re-simulation).

Part of the study run by ``jaxarray reproduce`` (library: :mod:`jaxarray.study`); the stages it needs
are computed in ``--out`` (or reused from an earlier run there) and the file paths printed.

    python experiments/table3_flexible_optimum.py --out experiments/output/study   # the seed's settings
    python experiments/table3_flexible_optimum.py --out /tmp/study-quick --quick    # coarse preview
"""

from jaxarray.study import run_artifact

if __name__ == "__main__":
    raise SystemExit(run_artifact("table3"))
