#!/usr/bin/env bash
# Whether the rigid optimum moves with the LN approach-speed floor (Params.impact_velocity_floor, our departure from
# MODEL.md; benchmarks/impact_floor.py measures the indices): the seed's rigid 5 x 5 sweep (8 s) and the
# hierarchical optimization on it (the CLI defaults), once per floor, the same commands otherwise.
#
#   bash benchmarks/impact_floor_optimum.sh [OUTDIR]      # default benchmarks/results/impact_floor_optimum
#
# Writes OUTDIR/floor_<value>/{sweep,optimize}/ (each command's own folder, less the figures and the 1.4 MB
# feasible_samples.csv; optimum.csv, redesign.csv and verification.csv hold the chosen designs) and
# OUTDIR/optima.csv, the chosen design of each floor.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out="${1:-$root/benchmarks/results/impact_floor_optimum}"
jaxarray="${JAXARRAY:-$root/.venv/bin/jaxarray}"
floors="0.001 0.01"  # the default, and ten times it
mkdir -p "$out"
for floor in $floors; do
  dir="$out/floor_$floor"
  "$jaxarray" sweep --system rigid --grid 5x5 --set "impact_velocity_floor=$floor" --out "$dir/sweep" --quiet \
    $( [ -d "$dir/sweep" ] && echo --resume )
  [ -f "$dir/optimize/optimum.csv" ] || "$jaxarray" optimize --sweep "$dir/sweep" --out "$dir/optimize" --quiet
  rm -f "$dir"/optimize/*.png "$dir/optimize/feasible_samples.csv"
done
{
  head -n 1 "$out/floor_${floors%% *}/optimize/optimum.csv" | sed 's/^/impact_velocity_floor,/'
  for floor in $floors; do tail -n +2 "$out/floor_$floor/optimize/optimum.csv" | sed "s/^/$floor,/"; done
} > "$out/optima.csv"
cat "$out/optima.csv"
