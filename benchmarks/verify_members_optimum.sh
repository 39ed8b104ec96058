#!/usr/bin/env bash
# Whether the rigid optimum holds still under round-off with a verification ensemble
# (HierarchicalSettings.verify_members, `jaxarray optimize --verify-members M`): the seed's rigid 5 x 5 sweep (8 s)
# twice, on one CPU device and on two (two programs: their chaotic indices differ by round-off), and on each the
# hierarchical optimization with its defaults, verified with one run per design and with the median of five, its
# verification runs on one device and on two (again other programs).
#
#   bash benchmarks/verify_members_optimum.sh [OUTDIR]      # default benchmarks/results/verify_members_optimum
#
# Writes OUTDIR/sweep_d<D>/ (indices.csv and sweep.json of each sweep), OUTDIR/sweep_d<D>_m<M>_d<V>/ (each
# optimization less its figures and feasible_samples.csv) and OUTDIR/optima.csv: per sweep, members and
# verification devices, the chosen design, the rounds used and whether the refinement converged.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out="${1:-$root/benchmarks/results/verify_members_optimum}"
jaxarray="${JAXARRAY:-$root/.venv/bin/jaxarray}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
mkdir -p "$out"
echo "sweep_devices,verify_members,verify_devices,stiffness,residual_preload_pi,rounds,converged" > "$out/optima.csv"
for sd in 1 2; do
  "$jaxarray" sweep --system rigid --grid 5x5 --cpu-devices "$sd" --out "$work/sweep_d$sd" --quiet --compile-cache off
  mkdir -p "$out/sweep_d$sd" && cp "$work/sweep_d$sd"/{indices.csv,sweep.json} "$out/sweep_d$sd/"
  for m in 1 5; do
    for vd in 1 2; do
      dir="$out/sweep_d${sd}_m${m}_d${vd}"
      XLA_FLAGS="--xla_force_host_platform_device_count=$vd" "$jaxarray" optimize --sweep "$work/sweep_d$sd" \
        --out "$dir" --quiet --verify-members "$m" --compile-cache off
      rm -rf "$dir"/*.png "$dir/feasible_samples.csv" "$dir/verify"
      python3 - "$dir" "$sd" "$m" "$vd" >> "$out/optima.csv" <<'PY'
import json, sys
d = json.load(open(f"{sys.argv[1]}/optimization.json"))
k, t = d["optimum"]["x"]
print(f"{sys.argv[2]},{sys.argv[3]},{sys.argv[4]},{k:.6g},{t:.6g},{d['rounds_used']},{d['converged']}")
PY
    done
  done
done
cat "$out/optima.csv"
