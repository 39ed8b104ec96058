"""Interleaved timed runs of programs in their own processes (shared by the A/B scripts in ``benchmarks/``).

On a shared machine single timings move by up to 2x between minutes, so two programs are compared by alternating
their timed runs (A, B, A, B, ...), each side in its own process, where both see the same load. A child prints one
line once it is ready (compiled, with whatever it reports), then one line per line it reads on stdin (one timed run).
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable, Hashable, Mapping, Sequence


def interleaved(children: Mapping[Hashable, tuple[Sequence[str], Mapping[str, str]]], rounds: int, *,
                cwd: str | None = None, on_ready: Callable[[Hashable, str], None] | None = None
                ) -> tuple[dict[Hashable, str], dict[Hashable, list[str]]]:
    """Start each child (``label -> (argv after the interpreter, environment)``) and wait for its ready line before
    the next (compiles do not overlap), then request ``rounds`` runs of each in turn. Returns (ready line per label,
    the run lines per label), stripped; ``on_ready(label, line)`` is called as each child gets ready."""
    procs, ready = {}, {}
    try:
        for label, (argv, env) in children.items():
            proc = subprocess.Popen([sys.executable, *argv], env=dict(env), stdin=subprocess.PIPE,
                                    stdout=subprocess.PIPE, text=True, cwd=cwd)
            procs[label] = proc
            ready[label] = proc.stdout.readline().strip()
            if on_ready is not None:
                on_ready(label, ready[label])
        runs = {label: [] for label in procs}
        for _ in range(rounds):
            for label, proc in procs.items():
                proc.stdin.write("run\n")
                proc.stdin.flush()
                runs[label].append(proc.stdout.readline().strip())
    finally:
        for proc in procs.values():
            proc.stdin.close()
            proc.wait()
    return ready, runs
