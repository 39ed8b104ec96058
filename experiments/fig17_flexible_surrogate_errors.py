"""Fig. 17 analog: relative errors of the rigid-flexible system's RBF surrogates.

Part of the study run by ``jaxarray reproduce`` (library: :mod:`jaxarray.study`); the stages it needs
are computed in ``--out`` (or reused from an earlier run there) and the file paths printed.

    python experiments/fig17_flexible_surrogate_errors.py --out experiments/output/study   # the seed's settings
    python experiments/fig17_flexible_surrogate_errors.py --out /tmp/study-quick --quick    # coarse preview
"""

from jaxarray.study import run_artifact

if __name__ == "__main__":
    raise SystemExit(run_artifact("fig17"))
