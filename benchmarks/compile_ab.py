"""Compile and run time of the suite's costliest programs (``compile_cost.py``'s), this working tree against another
git revision: each program and side in its own process, the two sides interleaved in each round, under the tests'
XLA settings (jaxarray's options, the classic emitter).

    python benchmarks/compile_ab.py 58ac0bb --programs forward reverse --rounds 3 \
        --out benchmarks/results/compile_ab_stop_gradient.json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import tempfile
from pathlib import Path

from compile_cost import CLASSIC, PROGRAMS, measure
from machine import machine_info

from jaxarray.results import write_json

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rev", help="the git revision to compare the working tree with")
    ap.add_argument("--programs", nargs="+", choices=PROGRAMS, default=list(PROGRAMS))
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "compile_ab.json")
    args = ap.parse_args()
    rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", args.rev], capture_output=True, text=True,
                         check=True).stdout.strip()
    machine = machine_info()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        other = Path(tmp) / "rev"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(other), rev], check=True)
        try:
            for program in args.programs:
                for k in range(args.rounds):
                    for side, tree in (("rev", other), ("tree", ROOT)):
                        row = {"program": program, "side": side, "round": k,
                               **measure(program, {"XLA_FLAGS": CLASSIC}, tree)}
                        print(json.dumps(row), flush=True)
                        rows.append(row)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(other)], check=False)
    machine["load_average_at_end"] = list(os.getloadavg())
    write_json(args.out, {"benchmark": "compile_ab", "rev": rev, "machine": machine, "rows": rows})
    print(f"-> {args.out}")


if __name__ == "__main__":
    main()
