#!/usr/bin/env bash
# The portable build against a -DVSL_NATIVE=ON build, interleaved in one run (docs/performance.md).
# Each round runs `vsl bench simulator` with 0 and 16 AVs per road on
# both builds, alternating, and prints per round:
#   portable / native               full solver, the ratio the portable build must keep
#   portable / native bare loop     against the bare Godunov loop of the native build
#                                   (-O3 -march=native), timed in the same round
#   path                            the instruction-set path the portable build ran
# then the range over rounds. Timings are noisy on a shared machine: compare ratios.
# Usage: scripts/bench_isa.sh PORTABLE_BUILD_DIR NATIVE_BUILD_DIR [rounds] [bench args...]
#   e.g. scripts/bench_isa.sh build build-native 5 --envs 64 --cells 512 --seconds 4
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: scripts/bench_isa.sh PORTABLE_BUILD_DIR NATIVE_BUILD_DIR [rounds] [bench args...]" >&2
  exit 2
fi
portable="$1/vsl"
native="$2/vsl"
rounds="${3:-5}"
shift $(($# < 3 ? $# : 3))
args=("$@")
[ ${#args[@]} -eq 0 ] && args=(--envs 64 --cells 512 --seconds 4)
for b in "$portable" "$native"; do
  [ -x "$b" ] || { echo "bench_isa: $b: not built" >&2; exit 2; }
done
value() { sed -n "s/^$1=//p"; }
echo "# $(uptime)"
rows=$(mktemp)
trap 'rm -f "$rows"' EXIT
echo "round avs portable native ratio native_bare ratio_bare portable_bare path"
for r in $(seq 1 "$rounds"); do
  for avs in 0 16; do
    p=$("$portable" bench simulator "${args[@]}" --avs "$avs")
    n=$("$native" bench simulator "${args[@]}" --avs "$avs")
    pc=$(value cell_updates_per_s <<<"$p")
    pb=$(value bare_cell_updates_per_s <<<"$p")
    nc=$(value cell_updates_per_s <<<"$n")
    nb=$(value bare_cell_updates_per_s <<<"$n")
    path=$(value isa <<<"$p")
    awk -v r="$r" -v a="$avs" -v pc="$pc" -v nc="$nc" -v nb="$nb" -v pb="$pb" -v path="$path" \
      'BEGIN { printf "%d %d %.3g %.3g %.3f %.3g %.3f %.3g %s\n", r, a, pc, nc, pc / nc, nb, pc / nb, pb, path }'
  done
done | tee "$rows"
awk '
  { k = $2; n[k]++; r = $5; b = $7
    if (n[k] == 1 || r < rmin[k]) rmin[k] = r; if (n[k] == 1 || r > rmax[k]) rmax[k] = r
    if (n[k] == 1 || b < bmin[k]) bmin[k] = b; if (n[k] == 1 || b > bmax[k]) bmax[k] = b }
  END { for (k in n) printf "avs=%d: portable/native %.2f-%.2f, portable/native bare loop %.2f-%.2f (%d rounds)\n", k, rmin[k], rmax[k], bmin[k], bmax[k], n[k] }' "$rows"
echo "# $(uptime)"
