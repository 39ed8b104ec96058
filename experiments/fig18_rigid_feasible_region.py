"""Fig. 18 analog: layer-1 (ASA) feasible region and latch-time distribution, rigid system.

Part of the study run by ``jaxarray reproduce`` (library: :mod:`jaxarray.study`); the stages it needs
are computed in ``--out`` (or reused from an earlier run there) and the file paths printed.

    python experiments/fig18_rigid_feasible_region.py --out experiments/output/study   # the seed's settings
    python experiments/fig18_rigid_feasible_region.py --out /tmp/study-quick --quick    # coarse preview
"""

from jaxarray.study import run_artifact

if __name__ == "__main__":
    raise SystemExit(run_artifact("fig18"))
