"""Where a cold test run's time goes: the README's test command with a fresh compile cache, and per test the
seconds JAX spent tracing, lowering and compiling (``tests/conftest.py``'s ``JAXARRAY_COMPILE_LOG``).

    python benchmarks/suite_compile.py               # runs the suite cold (~10 min on 2 cores), then summarizes
    python benchmarks/suite_compile.py --log FILE --elapsed-s 699   # summarizes an earlier run's log only
    XLA_FLAGS=--xla_cpu_use_fusion_emitters=true python benchmarks/suite_compile.py \
        --out benchmarks/results/suite_compile_fusion_emitters.json   # under XLA's default CPU code generator

Writes ``benchmarks/results/suite_compile.json``: the suite's elapsed time and exit status, totals over all
tests (wall seconds summed over both workers; trace, lower and compile seconds and counts), per test file,
and the slowest tests. Compile times in the main processes only: subprocesses (CLI, notebooks, the
two-process sweep) count in wall time.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine import machine_info

from jaxarray.results import write_json

ROOT = Path(__file__).resolve().parents[1]
COMMAND = [sys.executable, "-m", "pytest", "-q", "-n", "2", "--dist", "loadfile", "--no-loadscope-reorder"]
KEYS = ("wall_s", "trace_s", "lower_s", "compile_s", "compile_n", "cache_read_n")


def run_cold(log: Path) -> dict:
    """The test command with an empty compile cache; returns its elapsed seconds and exit status."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, JAXARRAY_TEST_CACHE=str(Path(cache) / "jax"), XDG_CACHE_HOME=cache,
                   JAXARRAY_COMPILE_LOG=str(log))
        t0 = time.perf_counter()
        rc = subprocess.run(COMMAND, cwd=ROOT, env=env).returncode
        return {"elapsed_s": time.perf_counter() - t0, "returncode": rc}


def summarize(log: Path, top: int = 25) -> dict:
    """Totals, per-file sums and the ``top`` slowest tests of a compile log."""
    rows = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
    total = collections.Counter()
    files: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    for r in rows:
        for k in KEYS:
            total[k] += r.get(k, 0)
            files[r["test"].split("::")[0]][k] += r.get(k, 0)
    r3 = lambda c: {k: round(c[k], 2) for k in KEYS}  # noqa: E731
    slowest = sorted(rows, key=lambda r: -r["wall_s"])[:top]
    return {
        "n_tests": len(rows),
        "total": r3(total),
        "per_file": {f: r3(c) for f, c in sorted(files.items(), key=lambda x: -x[1]["wall_s"])},
        "slowest": [{"test": r["test"], **{k: round(r.get(k, 0), 2) for k in KEYS}} for r in slowest],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", type=Path, help="summarize this compile log instead of running the suite")
    ap.add_argument("--elapsed-s", type=float, help="with --log: that run's elapsed seconds, for the record")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "suite_compile.json")
    args = ap.parse_args()
    machine = machine_info()
    run = {}
    if args.log is None:
        args.log = Path(tempfile.mkdtemp()) / "compile_log.jsonl"
        run = run_cold(args.log)
    elif args.elapsed_s is not None:
        run = {"elapsed_s": args.elapsed_s}
    out = {"machine": machine, "command": " ".join(COMMAND[1:]), "ran_suite_cold": "returncode" in run, **run,
           **summarize(args.log)}
    write_json(args.out, out)
    print(json.dumps(out["total"]), f"-> {args.out}")


if __name__ == "__main__":
    main()
