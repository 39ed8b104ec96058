"""The command line of one ``experiments/figNN_*.py`` script: one artifact of the study."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from .artifacts import ARTIFACTS
from .reproduce import ReproduceMismatchError, Study, StudySettings

__all__ = ["run_artifact"]


def run_artifact(key: str, argv: Sequence[str] | None = None) -> int:
    """Command line of one ``experiments/`` script: computes (or reuses) the stages that ``key`` needs in
    ``--out`` and writes it. A folder that already holds a study is used with its own settings and
    parameters; a new one gets the seed's settings, or the coarse preview with ``--quick``."""
    from tqdm.auto import tqdm

    ap = argparse.ArgumentParser(description=f"{ARTIFACTS[key][0]} (seed analog; part of `jaxarray reproduce`).")
    ap.add_argument("--out", default="experiments/output/study", help="study folder, shared with `jaxarray reproduce`"
                    "; a folder holding a study is used with its settings (default: %(default)s)")
    ap.add_argument("--quick", action="store_true", help="a new folder: coarse preview (3 x 3 grid, 5 s, small "
                                                         "budgets)")
    ap.add_argument("--quiet", action="store_true", help="no progress bars or stage lines")
    args = ap.parse_args(argv)
    log = None if args.quiet else (lambda line: tqdm.write(f"{key}: {line}", file=sys.stderr))
    try:
        if (Path(args.out) / "reproduce.json").exists():
            study = Study.open(args.out, progress=not args.quiet, log=log)
            if args.quick and not study.settings.quick:
                raise ReproduceMismatchError(f"{args.out} holds a study with other settings than --quick")
        else:
            settings = StudySettings.quick_preview() if args.quick else StudySettings()
            study = Study(args.out, settings, progress=not args.quiet, log=log)
    except ReproduceMismatchError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for path in study.artifact(key):
        print(path)
    return 0
