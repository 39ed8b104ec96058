#!/usr/bin/env bash
# The seed's flexible 5 x 5 clearance-joint sweep (8 s, the CLI's default devices: one per core) with jaxarray's XLA
# options (jaxarray.xla_flags) and with XLA's defaults (JAXARRAY_XLA_FLAGS=0), one after the other, each with a
# fresh compile cache; wall and user CPU by time(1) -> benchmarks/results/sweep_5x5_flexible_xla_flags/times.txt.
#     bash benchmarks/sweep_xla_flags.sh
set -euo pipefail
cd "$(dirname "$0")/.."
out=benchmarks/results/sweep_5x5_flexible_xla_flags
rm -rf "$out" && mkdir -p "$out"
for side in jaxarray xla_defaults; do
    flag=1; [ "$side" = xla_defaults ] && flag=0
    XDG_CACHE_HOME="$(mktemp -d)" JAXARRAY_XLA_FLAGS=$flag /usr/bin/time -f "$side wall %e s user %U s" -a -o "$out/times.txt" \
        jaxarray sweep --system flexible --grid 5x5 --out "$out/$side" --quiet --no-series
    rm -rf "$out/$side/chunks"
done
cat "$out/times.txt"
