#!/usr/bin/env bash
# A long session through `estimate` and `diagnose`: memory, time and progress
# over N frames.
#
#   bench/long_session.sh BUILD_DIR [N] [SCENE]
#
# Renders SCENE (default: the built-in scene, 12 frames) once with hw_sim, then
# makes an N-frame session (default 20000) whose frames are hard links to those
# renders in turn (the frames differ only in their index and timestamp: the
# estimator does the same work on each; no truth.jsonl, as a captured
# session). Runs `estimate --jobs 2` and `diagnose` on it under /usr/bin/time
# and prints wall time, CPU time and peak RSS of each (both show their progress
# on a terminal: run one by hand to see it). The folder is removed at the end.
set -euo pipefail
BUILD=${1:?usage: bench/long_session.sh BUILD_DIR [N] [SCENE]}
N=${2:-20000}
SCENE=${3:-}
BM="$BUILD/bin/blurmatch"
[[ -x $BM ]] || { echo "long_session: no $BM (build the blurmatch target)" >&2; exit 2; }
[[ $N =~ ^[0-9]+$ && $N -gt 0 ]] || { echo "long_session: N must be a positive whole number, not \"$N\"" >&2; exit 2; }
command -v jq >/dev/null || { echo "long_session: jq is needed" >&2; exit 2; }
WORK=$(mktemp -d /tmp/long-session-XXXXXX)
trap 'rm -rf "$WORK"' EXIT

if [[ -n $SCENE ]]; then "$BM" simulate --scene "$SCENE" --out "$WORK/base" --jobs 2 >/dev/null
else "$BM" simulate --out "$WORK/base" --jobs 2 >/dev/null; fi
mapfile -t lines <"$WORK/base/frames.jsonl"
K=${#lines[@]}
S="$WORK/long"
mkdir -p "$S/frames"
cp "$WORK/base/session.json" "$S/session.json"
stamp() { sed -n 's/.*"timestamp_ns":\([0-9]*\).*/\1/p' <<<"$1"; }  # jq would round 19 digits
t0=$(stamp "${lines[0]}")
period=$(( $(stamp "${lines[1]}") - t0 ))
echo "long_session: building a $N-frame session from $K renders (hard links) in $S" >&2
awk -v n="$N" -v k="$K" -v t0="$t0" -v p="$period" -v dir="$S" -v base="$WORK/base" '
  # t0 has 19 digits, beyond a double: add the offset to its last 15 digits
  # (exact in a double up to 9e15), carrying into the leading ones.
  function add(t, d,   hi, lo) { hi = substr(t, 1, length(t) - 15) + 0; lo = substr(t, length(t) - 14) + d
    if (lo >= 1e15) { hi += 1; lo -= 1e15 }
    return sprintf("%d%015.0f", hi, lo) }
  BEGIN {
    for (i = 0; i < n; ++i) {
      f = sprintf("frames/%06d.png", i)
      printf "{\"index\":%d,\"file\":\"%s\",\"timestamp_ns\":%s,\"exposure_us\":8000.0,\"gain_db\":0.0,\"trigger_index\":%d,\"status\":\"ok\"}\n", i, f, add(t0, i * p), i > dir "/frames.jsonl"
      print base "/frames/" sprintf("%06d.png", i % k) "\t" dir "/" f
    }
  }' | while IFS=$'\t' read -r from to; do ln "$from" "$to"; done
measure() {  # label, command...
  local label=$1; shift
  local rc=0
  /usr/bin/time -f "%e %U %S %M" -o "$WORK/time" "$@" >"$WORK/$label.out" 2>"$WORK/$label.err" || rc=$?
  read -r wall user sys rss < <(tail -n 1 "$WORK/time")
  local last="exit $rc"
  [[ $rc -eq 0 ]] || last="exit $rc: $(tail -n 1 "$WORK/$label.err")"
  printf '| %s | %s | %.0f | %.0f | %.0f | %s |\n' "$label" "$N" "$wall" "$(awk -v u="$user" -v s="$sys" 'BEGIN { print u + s }')" \
    "$((rss / 1024))" "$last"
}
echo "## A $N-frame session ($(nproc) cores, load $(cut -d' ' -f1 /proc/loadavg), $(date -u +%Y-%m-%d))"
echo
echo "Command: \`bench/long_session.sh $BUILD $N${SCENE:+ $SCENE}\`"
echo
echo "| verb | frames | wall s | CPU s | peak RSS MiB | result |"
echo "| --- | --- | --- | --- | --- | --- |"
measure estimate "$BM" estimate "$S" --jobs 2 --json "$WORK/estimate.json"
measure diagnose "$BM" diagnose "$S" --json "$WORK/diagnose.json"
echo
jq -r '"estimate: \(.frames | length) frame results; statuses: \([.frames[].status] | group_by(.) | map("\(.[0]) \(length)") | join(", "))"' \
  "$WORK/estimate.json" 2>/dev/null || echo "estimate: no JSON ($(tail -n 1 "$WORK/estimate.err"))"
jq -r '"diagnose: chi2/dof \(.chi2_dof), \(.frames | length) frames in the fit, verdict: \(.verdict | tostring | .[0:120])"' \
  "$WORK/diagnose.json" 2>/dev/null || echo "diagnose: no JSON ($(tail -n 1 "$WORK/diagnose.err"))"
