#!/bin/sh
# The local engine's throughput: N simulated sessions (the default scene's
# variations: its seed, and every frame's r moved by a grid step) through the
# steps STEPS, once with --jobs 1 and once with --jobs J (the cores), then the
# rerun of the second (no work). Results go to docs/benchmarks.md and docs/batch.md.
#
#   bench/bench_batch.sh BUILD_DIR [N] [STEPS] [J]
#
# N defaults to 20, STEPS to "estimate" (simulate + estimate; "estimate, diagnose"
# adds the diagnosis), J to nproc. Prints wall time, items per minute and the
# speed-up. The machine's load is printed before and after: a shared machine's
# other work slows both runs, and not by the same amount.
set -eu
BUILD=${1:?usage: bench/bench_batch.sh BUILD_DIR [N] [STEPS] [J]}
N=${2:-20}
STEPS=${3:-estimate}
J=${4:-$(nproc)}
BM="$BUILD/bin/blurmatch"
[ -x "$BM" ] || { echo "no $BM (build the blurmatch target)" >&2; exit 2; }
WORK=$(mktemp -d /tmp/bench-batch-XXXXXX)
trap 'rm -rf "$WORK"' EXIT
# N items: seeds 1..N, every frame's r_px set to 0.5 + 0.1 (k mod 20).
{
  echo "steps: [$STEPS]"
  echo "scenes:"
  k=0
  while [ "$k" -lt "$N" ]; do
    echo "  - {scene: default, name: v$k, set: {seed: $((k + 1)), \"frames[*].r_px\": 0.$((5 + k % 5))$((k % 4))}}"
    k=$((k + 1))
  done
} > "$WORK/m.yaml"
now() { date +%s.%N; }
echo "load before: $(cut -d' ' -f1-3 /proc/loadavg), $(nproc) cores"
t0=$(now)
"$BM" batch "$WORK/m.yaml" --out "$WORK/one" --jobs 1 >/dev/null
t1=$(now)
"$BM" batch "$WORK/m.yaml" --out "$WORK/two" --jobs "$J" >/dev/null
t2=$(now)
"$BM" batch "$WORK/m.yaml" --out "$WORK/two" --jobs "$J" >/dev/null 2>&1
t3=$(now)
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
awk -v n="$N" -v j="$J" -v a="$t0" -v b="$t1" -v c="$t2" -v d="$t3" -v steps="$STEPS" 'BEGIN {
  one = b - a; two = c - b; re = d - c
  printf "%d items (default scene, 12 frames 640x480; simulate + %s)\n", n, steps
  printf "--jobs 1: %.1f s, %.1f items/min\n", one, 60 * n / one
  printf "--jobs %d: %.1f s, %.1f items/min, speed-up %.2fx\n", j, two, 60 * n / two, one / two
  printf "rerun (nothing to do): %.2f s\n", re
}'
cmp -s "$WORK/one/summary.csv" "$WORK/two/summary.csv" || \
  echo "(summary.csv differs only in the seconds column: $(cut -d, -f1-25 "$WORK/one/summary.csv" | md5sum | cut -c1-8) vs $(cut -d, -f1-25 "$WORK/two/summary.csv" | md5sum | cut -c1-8))"
