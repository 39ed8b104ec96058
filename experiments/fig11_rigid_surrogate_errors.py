"""Fig. 11 analog: relative errors of the rigid system's RBF surrogates (leave-one-out, held-out Sobol
designs, verification designs).

Part of the study run by ``jaxarray reproduce`` (library: :mod:`jaxarray.study`); the stages it needs
are computed in ``--out`` (or reused from an earlier run there) and the file paths printed.

    python experiments/fig11_rigid_surrogate_errors.py --out experiments/output/study   # the seed's settings
    python experiments/fig11_rigid_surrogate_errors.py --out /tmp/study-quick --quick    # coarse preview
"""

from jaxarray.study import run_artifact

if __name__ == "__main__":
    raise SystemExit(run_artifact("fig11"))
