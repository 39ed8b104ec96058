"""Table 4 analog: the rigid system's choice as the T_s weight is raised, with its distance to the
rigid-flexible optimum.

Part of the study run by ``jaxarray reproduce`` (library: :mod:`jaxarray.study`); the stages it needs
are computed in ``--out`` (or reused from an earlier run there) and the file paths printed.

    python experiments/table4_rigid_redesign.py --out experiments/output/study   # the seed's settings
    python experiments/table4_rigid_redesign.py --out /tmp/study-quick --quick    # coarse preview
"""

from jaxarray.study import run_artifact

if __name__ == "__main__":
    raise SystemExit(run_artifact("table4"))
