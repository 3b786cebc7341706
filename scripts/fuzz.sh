#!/usr/bin/env bash
# Fuzzes every reader of outside input with libFuzzer under ASan + UBSan.
#
#   scripts/fuzz.sh             each harness for 20 s (what CI runs: about 3.5 minutes in all)
#   scripts/fuzz.sh HOURS       a longer run: HOURS in all, shared equally by the harnesses
#   FUZZ_SECONDS=60 scripts/fuzz.sh   each harness for 60 s
#   scripts/fuzz.sh --build     only build the harnesses (scripts/test.sh does it in the background)
#
# Builds build-fuzz/ with clang (the libraries instrumented, only the harnesses
# linked), runs each harness on a copy of its seed corpus (fuzz/corpus/NAME/; new
# inputs go to build-fuzz/corpus/NAME/), and stops at the first crash, leak,
# undefined behaviour, timeout (10 s an input) or memory blow-up (1 GB): the input
# is saved as build-fuzz/artifacts/NAME/crash-* and the script exits 1. Prints the
# number of executions of each harness.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${FUZZ_BUILD_DIR:-build-fuzz}
HARNESSES=(session png config scene obj calibration camera_model diagnosis rig_index json_structure batch_manifest)
build_only=""
if [[ "${1:-}" == "--build" ]]; then
  build_only=1
  shift
fi
# The short run (CI) starts from a fixed seed, so that its findings repeat; a long
# run (HOURS) from a random one. FUZZ_SEED overrides both.
if [[ $# -ge 1 ]]; then
  seconds=$(awk -v h="$1" -v n=${#HARNESSES[@]} 'BEGIN { printf "%d", h * 3600 / n }')
  seed=${FUZZ_SEED:-0}
else
  seconds=${FUZZ_SECONDS:-20}
  seed=${FUZZ_SEED:-1}
fi
if ! command -v clang++ >/dev/null; then
  echo "fuzz: clang++ is missing (scripts/install-deps.sh installs clang)" >&2
  exit 1
fi
if [[ ! -f "$BUILD/build.ninja" ]]; then
  CC=clang CXX=clang++ cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1" \
    -DBLURMATCH_FUZZ=ON -DBLURMATCH_BUILD_TESTS=OFF -DBLURMATCH_BUILD_BENCH=OFF -DBLURMATCH_PCH=OFF >/dev/null
fi
targets=()
for h in "${HARNESSES[@]}"; do targets+=("fuzz_$h"); done
echo "fuzz: building ${#targets[@]} harnesses in $BUILD/ (log: $BUILD/build.log)"
if ! nice -n 10 cmake --build "$BUILD" -j "$(nproc)" --target "${targets[@]}" >"$BUILD/build.log" 2>&1; then
  tail -n 40 "$BUILD/build.log"
  echo "fuzz: the build failed" >&2
  exit 1
fi
[[ -n "$build_only" ]] && { echo "fuzz: built"; exit 0; }
total=0
failed=0
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=0 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
# The harnesses write each input as the file its reader opens (fuzz/fuzz_support.h):
# in memory (/dev/shm) where there is one, not through the disk for every execution.
# A folder of this run's own, removed at the end (each harness process makes its own in it).
scratch_base=/tmp
[[ -d /dev/shm && -w /dev/shm ]] && scratch_base=/dev/shm
TMPDIR=$(mktemp -d "$scratch_base/blurmatch-fuzz.XXXXXX")
export TMPDIR
trap 'rm -rf "$TMPDIR"' EXIT
for h in "${HARNESSES[@]}"; do
  corpus="$BUILD/corpus/$h"
  artifacts="$BUILD/artifacts/$h"
  mkdir -p "$corpus" "$artifacts"
  [[ -d "fuzz/corpus/$h" ]] && cp -n fuzz/corpus/$h/* "$corpus/" 2>/dev/null || true
  log="$BUILD/fuzz_$h.log"
  if "$BUILD/fuzz/fuzz_$h" "$corpus" -max_total_time="$seconds" -seed="$seed" -timeout=10 -rss_limit_mb=1024 \
       -max_len=65536 -print_final_stats=1 -artifact_prefix="$artifacts/" >"$log" 2>&1; then
    status=ok
  else
    status=FAILED
    failed=1
  fi
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  runs=${runs:-0}
  total=$((total + runs))
  printf "fuzz: %-13s %10s executions in %4d s  %s\n" "$h" "$runs" "$seconds" "$status"
  if [[ $status == FAILED ]]; then
    grep -E "ERROR|SUMMARY|runtime error|Test unit written" "$log" | head -n 20
    echo "fuzz: $h found a problem; the input is in $artifacts/ (log: $log)" >&2
  fi
done
echo "fuzz: $total executions in all"
exit $failed
