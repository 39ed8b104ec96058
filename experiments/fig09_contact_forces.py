"""Fig. 9 analog: normal contact force at each clearance joint vs time for the example design,
rigid and rigid-flexible system.

Part of the study run by ``jaxarray reproduce`` (library: :mod:`jaxarray.study`); the stages it needs
are computed in ``--out`` (or reused from an earlier run there) and the file paths printed.

    python experiments/fig09_contact_forces.py --out experiments/output/study   # the seed's settings
    python experiments/fig09_contact_forces.py --out /tmp/study-quick --quick    # coarse preview
"""

from jaxarray.study import run_artifact

if __name__ == "__main__":
    raise SystemExit(run_artifact("fig09"))
