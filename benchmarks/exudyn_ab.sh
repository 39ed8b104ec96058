#!/usr/bin/env bash
# The Exudyn side-by-side of the working tree against another git revision, run at the same time on the two
# CPUs of a 2-core machine and then again with the CPUs swapped, so that both see the same load (modified
# Newton, one agreement design; each run's ratio is against its own Exudyn run).
#
#   bash benchmarks/exudyn_ab.sh REV [OUTDIR]      # OUTDIR default benchmarks/results/exudyn_ab
#
# Writes OUTDIR/{rev,tree}_{a,b}.json (and .log); a = tree on CPU 1, rev on CPU 0; b = swapped.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
rev="${1:?usage: exudyn_ab.sh REV [OUTDIR]}"
out="$(mkdir -p "${2:-$root/benchmarks/results/exudyn_ab}" && cd "${2:-$root/benchmarks/results/exudyn_ab}" && pwd)"
python="${PYTHON:-$root/.venv/bin/python}"
other="$(mktemp -d)/other"
git -C "$root" worktree add --detach -q "$other" "$rev"
trap 'git -C "$root" worktree remove --force "$other"' EXIT
run() {  # tree cpu output
  (cd "$1" && PYTHONPATH="$1" "$python" benchmarks/exudyn_side_by_side.py --newton modified --designs 0.2:1pi \
    --pin-cpu "$2" --out "$3" > "$3.log" 2>&1)
}
run "$root" 1 "$out/tree_a.json" & run "$other" 0 "$out/rev_a.json" & wait
run "$root" 0 "$out/tree_b.json" & run "$other" 1 "$out/rev_b.json" & wait
echo "$rev $(git -C "$root" rev-parse "$rev")" > "$out/revision.txt"
