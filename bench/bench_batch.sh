#!/bin/sh
# The local engine's throughput: simulated sessions (the default scene's
# variations: a grid of every frame's r_px, 10 values, by the scene's seed)
# through simulate + STEPS.
#
#   bench/bench_batch.sh BUILD_DIR [N] [STEPS] [J] [SUBSET] [ROUNDS]
#
#   N       items of the full run (a multiple of 10; default 20)
#   STEPS   "estimate" (simulate + estimate, the default), "estimate, diagnose", ...
#   J       workers of the parallel runs (default nproc)
#   SUBSET  items of the speed-up runs (a multiple of 10, the first seeds of the
#           full run's grid; default N)
#   ROUNDS  speed-up rounds (default 1): each runs SUBSET items with --jobs 1,
#           then with --jobs J, back to back, so that both see the same load
#
# BASE_THREADS=T gives the --jobs 1 runs T threads an item (--threads T; default
# the engine's own choice, all the cores): BASE_THREADS=1 measures the pool
# against one single-threaded worker, the default against one worker that
# threads its verbs itself. SKIP_FULL=1 leaves out the full run.
#
# Then the full N items with --jobs J, and its rerun (nothing to do). Each run's
# wall time, items per minute and the load average before and after it are
# printed: a shared machine's other work slows the runs, and not all alike.
# The engine gives each item's verbs max(1, cores / workers) threads (--jobs 1:
# all the cores; --jobs J: cores / J). Results go to docs/benchmarks.md and
# docs/batch.md.
#
#   bench/bench_batch.sh build 200 "estimate, diagnose" 2 20 2   # the 200-session run
set -eu
BUILD=${1:?usage: bench/bench_batch.sh BUILD_DIR [N] [STEPS] [J] [SUBSET] [ROUNDS]}
N=${2:-20}
STEPS=${3:-estimate}
J=${4:-$(nproc)}
SUBSET=${5:-$N}
ROUNDS=${6:-1}
BM="$BUILD/bin/blurmatch"
[ -x "$BM" ] || { echo "no $BM (build the blurmatch target)" >&2; exit 2; }
[ $((N % 10)) -eq 0 ] && [ $((SUBSET % 10)) -eq 0 ] || { echo "N and SUBSET are multiples of 10" >&2; exit 2; }
WORK=$(mktemp -d /tmp/bench-batch-XXXXXX)
# BENCH_KEEP=1 keeps the batches' folders (said at the end), to look into them.
if [ -n "${BENCH_KEEP:-}" ]; then trap 'echo "kept $WORK"' EXIT; else trap 'rm -rf "$WORK"' EXIT; fi

# A manifest of K items: r_px of every frame at 10 values, by seeds 1 .. K/10.
manifest() {
  seeds=$(seq -s, 1 $(($1 / 10)))
  cat <<EOF
steps: [$STEPS]
scenes:
  - scene: default
    name: v
    grid: {"frames[*].r_px": [0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0, 3.5], seed: [$seeds]}
EOF
}
manifest "$N" > "$WORK/full.yaml"
manifest "$SUBSET" > "$WORK/subset.yaml"

now() { date +%s.%N; }
load() { cut -d' ' -f1-3 /proc/loadavg; }
cpu() { awk '{ print $14 + $15 + $16 + $17 }' /proc/$$/stat; }  # this shell's children, in clock ticks
TICK=$(getconf CLK_TCK)
# run LABEL MANIFEST OUT JOBS: one batch, timed, with the load around it.
run() {
  l0=$(load); c0=$(cpu); t0=$(now)
  extra=""
  [ "$4" = 1 ] && [ -n "${BASE_THREADS:-}" ] && extra="--threads $BASE_THREADS"
  # shellcheck disable=SC2086
  "$BM" batch "$2" --out "$3" --jobs "$4" $extra >"$WORK/last.out" 2>&1 || { cat "$WORK/last.out" >&2; exit 1; }
  t1=$(now); c1=$(cpu); l1=$(load)
  awk -v label="$1" -v a="$t0" -v b="$t1" -v ca="$c0" -v cb="$c1" -v tick="$TICK" -v l0="$l0" -v l1="$l1" \
      -v items="$(grep -o '^[0-9]* items' "$WORK/last.out" | cut -d' ' -f1)" 'BEGIN {
    w = b - a
    printf "%-28s %7.1f s wall  %6.1f items/min  %6.1f s CPU  load %s -> %s\n", label, w, 60 * items / w,
           (cb - ca) / tick, l0, l1
  }'
  echo "$t1 - $t0" | bc -l > "$WORK/last.secs"
}

echo "$(nproc) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')); simulate + $STEPS"
echo "default scene, 12 frames of 640x480; speed-up on $SUBSET items, $ROUNDS round(s); full run $N items"
one_total=0; par_total=0
r=1
while [ "$r" -le "$ROUNDS" ]; do
  run "round $r: $SUBSET items --jobs 1${BASE_THREADS:+ --threads $BASE_THREADS}" "$WORK/subset.yaml" "$WORK/one-$r" 1
  one=$(cat "$WORK/last.secs")
  run "round $r: $SUBSET items --jobs $J" "$WORK/subset.yaml" "$WORK/par-$r" "$J"
  par=$(cat "$WORK/last.secs")
  echo "round $r: speed-up $(echo "$one / $par" | bc -l | cut -c1-4)x"
  one_total=$(echo "$one_total + $one" | bc -l); par_total=$(echo "$par_total + $par" | bc -l)
  # The outputs are the same whatever the workers and threads (timings aside).
  for f in "$WORK/one-$r" "$WORK/par-$r"; do
    python3 -c 'import json,sys; s=json.load(open(sys.argv[1]));
[r.pop("seconds", None) for r in s["rows"]]; print(json.dumps(s, sort_keys=True))' "$f/summary.json" > "$f.norm"
  done
  cmp -s "$WORK/one-$r.norm" "$WORK/par-$r.norm" && echo "round $r: summary.json the same (seconds aside)" || \
    echo "round $r: summary.json DIFFERS between --jobs 1 and --jobs $J"
  r=$((r + 1))
done
echo "speed-up over all rounds: $(echo "$one_total / $par_total" | bc -l | cut -c1-4)x"
[ -n "${SKIP_FULL:-}" ] && exit 0
run "full: $N items --jobs $J" "$WORK/full.yaml" "$WORK/full" "$J"
run "rerun: $N items --jobs $J" "$WORK/full.yaml" "$WORK/full" "$J"
grep -E "items:.*done already" "$WORK/last.out" || true
