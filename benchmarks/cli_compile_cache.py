"""What the persistent compilation cache saves a user: wall time of the same ``jaxarray`` command run twice in
new processes, sharing a fresh cache folder (``--compile-cache DIR``, what every compiling command does by
default), against the same command with ``--compile-cache off`` (each run compiles afresh).

    python benchmarks/cli_compile_cache.py --out benchmarks/results/cli_compile_cache.json

Each case: one run with the cache off, then two with an empty cache folder (the first compiles and writes it, the
second reads it); wall time of the whole process (Python start and imports included), from this script.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine import cpu_jiffies, machine_info, stolen_share

from jaxarray.results import write_json

ROOT = Path(__file__).resolve().parents[1]
CASES = {
    "simulate rigid clearance 0.5 s": ["simulate", "--system", "rigid", "--t-end", "0.5", "--json", "--quiet"],
    "simulate flexible clearance 0.5 s": ["simulate", "--t-end", "0.5", "--json", "--quiet"],
    "sweep flexible clearance 2x2 0.2 s": ["sweep", "--grid", "2x2", "--t-end", "0.2", "--quiet"],
}


def _run(args: list[str], cache: str, outputs: Path | None, run: str) -> float:
    """Wall time of one ``jaxarray`` process; a sweep writes to its own folder ``outputs/sweep_<run>``."""
    cmd = [sys.executable, "-m", "jaxarray.cli", *args, "--compile-cache", cache]
    if outputs is not None:
        cmd += ["--out", str(outputs / f"sweep_{run}")]
    start = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "cli_compile_cache.json")
    args = ap.parse_args()
    rows = []
    for name, cmd in CASES.items():
        with tempfile.TemporaryDirectory() as tmp:
            outputs = Path(tmp) if cmd[0] == "sweep" else None  # a sweep needs --out
            cache = str(Path(tmp) / "cache")
            before = cpu_jiffies()
            off = _run(cmd, "off", outputs, "off")
            first = _run(cmd, cache, outputs, "first")
            second = _run(cmd, cache, outputs, "second")
            entries = sorted(p.stat().st_size for p in Path(cache).glob("*-cache"))
            row = dict(case=name, command="jaxarray " + " ".join(cmd), wall_s_cache_off=round(off, 2),
                       wall_s_first=round(first, 2), wall_s_second=round(second, 2),
                       cache_entries=len(entries), cache_bytes=sum(entries),
                       stolen_cpu_share=stolen_share(before))
        rows.append(row)
        print(f"{name:38s} off {off:6.1f} s  first {first:6.1f} s  second {second:6.1f} s  "
              f"({len(entries)} entries, {sum(entries) / 2**20:.1f} MiB)", flush=True)
    write_json(args.out, dict(machine=machine_info(), rows=rows))
    print("wrote", args.out)


if __name__ == "__main__":
    main()
