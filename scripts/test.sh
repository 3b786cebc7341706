#!/usr/bin/env bash
# The whole test suite, from a fresh clone: installs what is missing, builds the
# release tree (build/) and runs every test (unit, integration, hardware: the
# hardware tests report "skipped" where there is no rig) under a virtual X
# display; meanwhile builds the unit tests with AddressSanitizer + UBSan
# (build-asan/, at the lowest priority) and the libFuzzer harnesses (build-fuzz/),
# then runs the unit tests under the sanitizers and each fuzzer for 10 s.
#
#   scripts/test.sh              everything
#   SKIP_SANITIZERS=1 scripts/test.sh   (no sanitizer build, no fuzzing)
#   SKIP_FUZZ=1 scripts/test.sh
#   scripts/test.sh --load K     the same with K busy processes competing for the CPUs
#                                throughout (a loaded machine: no result may depend on
#                                how soon a thread runs)
#   scripts/test.sh --load K -- CTEST_ARGS...   only ctest of the release tree, with
#                                those arguments, under the load (e.g. -R 'RigCameras|Trigger';
#                                SKIP_BUILD=1: the tree is built already, no bootstrap)
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)

load=0
ctest_only=()
only=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --load) load="${2:?--load needs a count}"; shift 2 ;;
    --load=*) load="${1#--load=}"; shift ;;
    --) shift; only=1; ctest_only=("$@"); break ;;
    *) echo "test: unknown argument $1 (--load K [-- CTEST_ARGS...])" >&2; exit 2 ;;
  esac
done
[[ "$load" =~ ^[0-9]+$ ]] || { echo "test: --load takes a count, not \"$load\"" >&2; exit 2; }

# Cleanup on every exit (normal, error, Ctrl-C, SIGTERM): the busy loops and the
# background sanitizer build, each by its own process id.
load_pids=()
asan_pid=""
cleanup() {
  for p in "${load_pids[@]}"; do kill "$p" 2>/dev/null || true; done
  if [[ -n "$asan_pid" ]]; then kill "$asan_pid" 2>/dev/null || true; fi
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

[[ -n "${SKIP_BUILD:-}" && -n "$only" ]] || scripts/bootstrap.sh

# GigE Vision on loopback needs larger socket buffers (an 8 MiB stream buffer; docs/acquisition.md).
if [[ -w /proc/sys/net/core/rmem_max ]]; then
  sysctl -qw net.core.rmem_max=67108864 net.core.rmem_default=16777216 || true
fi
# One simulated GigE camera per loopback address (trap 2); Aravis serves a camera only on
# an address an interface holds, so give lo the ones the tests use (all of 127/8 is loopback).
if [[ $(id -u) -eq 0 ]] && command -v ip >/dev/null; then
  for a in 127.0.0.2 127.0.0.21 127.0.0.22 127.0.0.23 127.0.0.31 127.0.0.32 127.0.0.41 127.0.0.42 127.0.0.43 127.0.0.151 127.0.0.152; do
    ip addr show dev lo | grep -q "inet $a/" || ip addr add "$a/8" dev lo 2>/dev/null || true
  done
fi

if (( load > 0 )); then
  for ((i = 0; i < load; ++i)); do
    sh -c 'while :; do :; done' &
    load_pids+=($!)
  done
  echo "test: $load busy processes competing for the CPUs (${load_pids[*]})"
fi

if [[ -n "$only" ]]; then
  xvfb-run -a -s "-screen 0 1280x1024x24 -noreset" ctest --test-dir build --output-on-failure "${ctest_only[@]}"
  echo "test: done in $(( $(date +%s) - start )) s"
  exit 0
fi

# The sanitizer build (build-asan/, only the unit test executables and what
# they link) runs at the lowest priority beside the release tests, which wait
# on cameras, triggers and timers much of the time: it takes only the CPU they
# leave, so the tests see no extra load.
if [[ -z "${SKIP_SANITIZERS:-}" ]]; then
  if [[ ! -f build-asan/build.ninja ]]; then
    # -O1 -g1: quick to build, quick enough to run, line numbers in the
    # sanitizers' stack traces, asserts on.
    cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1" \
      -DBLURMATCH_SANITIZE=ON -DBLURMATCH_BUILD_BENCH=OFF >/dev/null
  fi
  targets=$(cmake --build build-asan --target help | sed -n 's/^\(unit_test_[A-Za-z0-9_]*\):.*/\1/p' | tr '\n' ' ')
  echo "test: building the sanitizer unit tests and the fuzzers in the background (build-asan/build.log, build-fuzz/build.log)"
  # The fuzz harnesses (clang, build-fuzz/) are built after them, in the same background job.
  ( nice -n 19 ninja -C build-asan -j "$(nproc)" $targets >build-asan/build.log 2>&1 &&
    { [[ -n "${SKIP_FUZZ:-}" ]] || nice -n 19 scripts/fuzz.sh --build >build-asan/fuzz-build.log 2>&1; } ) &
  asan_pid=$!
fi

echo "test: release suite (unit, integration, hardware) under Xvfb"
xvfb-run -a -s "-screen 0 1280x1024x24 -noreset" \
  ctest --test-dir build --output-on-failure -j 2 --timeout 600

if [[ -n "$asan_pid" ]]; then
  echo "test: unit tests under AddressSanitizer + UndefinedBehaviorSanitizer (build-asan/)"
  if ! wait "$asan_pid"; then
    asan_pid=""
    tail -n 60 build-asan/build.log
    echo "test: the sanitizer build failed (build-asan/build.log)" >&2
    exit 1
  fi
  asan_pid=""
  tail -n 1 build-asan/build.log
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=0 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir build-asan -L unit --output-on-failure -j 2 --timeout 900
  if [[ -z "${SKIP_FUZZ:-}" ]]; then
    # Every reader of outside input under libFuzzer, ASan and UBSan; a crash fails
    # the run with its input saved in build-fuzz/artifacts/ (docs/input-limits.md).
    echo "test: fuzzing each reader for ${FUZZ_SECONDS:-10} s (scripts/fuzz.sh)"
    FUZZ_SECONDS=${FUZZ_SECONDS:-10} scripts/fuzz.sh
  fi
fi
echo "test: all passed in $(( $(date +%s) - start )) s"
