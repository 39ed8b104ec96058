"""Fig. 8 analog: hinge angles of both panels vs time for the example design (K = 0.2 N m/rad,
theta_r = pi; the nearest grid design), rigid and rigid-flexible system.

Part of the study run by ``jaxarray reproduce`` (library: :mod:`jaxarray.study`); the stages it needs
are computed in ``--out`` (or reused from an earlier run there) and the file paths printed.

    python experiments/fig08_deployment_angles.py --out experiments/output/study   # the seed's settings
    python experiments/fig08_deployment_angles.py --out /tmp/study-quick --quick    # coarse preview
"""

from jaxarray.study import run_artifact

if __name__ == "__main__":
    raise SystemExit(run_artifact("fig08"))
