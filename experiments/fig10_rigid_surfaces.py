"""Fig. 10 analog: response surfaces of latch time, stabilization time, F_max, impulse sum (and lock
torque) over (K, theta_r), rigid system.

Part of the study run by ``jaxarray reproduce`` (library: :mod:`jaxarray.study`); the stages it needs
are computed in ``--out`` (or reused from an earlier run there) and the file paths printed.

    python experiments/fig10_rigid_surfaces.py --out experiments/output/study   # the seed's settings
    python experiments/fig10_rigid_surfaces.py --out /tmp/study-quick --quick    # coarse preview
"""

from jaxarray.study import run_artifact

if __name__ == "__main__":
    raise SystemExit(run_artifact("fig10"))
