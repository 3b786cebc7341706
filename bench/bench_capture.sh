#!/bin/sh
# Capture benchmarks through the production path (Aravis, GVSP on loopback,
# session writer) against the simulated camera; results go to docs/acquisition.md.
#
#   bench/bench_capture.sh BUILD_DIR [ADDRESS] [RATES]
#
# 1. Lossless rate: `blurmatch sim-camera --pattern 1024x768` (Mono8) in free run
#    at each rate of RATES (fps), `blurmatch capture --frames $FRAMES` (3000 by
#    default); lossless when every line is ok (no missing frame id, no
#    incomplete, no dropped). Prints the achieved rate and the session's counts.
# 2. Trigger-to-frame latency: the sim trigger at 30 Hz, $LATENCY_FRAMES frames
#    (300) at 1024x768; the session's stream_stats.latency (trigger edge -> first
#    packet at the host), mean, stddev (jitter), min, max.
# Needs: ADDRESS an interface address (default 127.0.0.40; as root the script
# adds it to lo), jq. Ends the camera it started.
set -eu
BUILD=${1:?usage: bench/bench_capture.sh BUILD_DIR [ADDRESS] [RATES]}
ADDRESS=${2:-127.0.0.40}
RATES=${3:-"100 150 200 250"}
FRAMES=${FRAMES:-3000}
LATENCY_FRAMES=${LATENCY_FRAMES:-300}
BM="$BUILD/bin/blurmatch"
[ -x "$BM" ] || { echo "no $BM (build the blurmatch target)" >&2; exit 2; }
command -v jq >/dev/null || { echo "jq is needed" >&2; exit 2; }
if ! ip -4 addr show dev lo | grep -q "inet $ADDRESS/"; then
  ip addr add "$ADDRESS/8" dev lo 2>/dev/null || { echo "cannot add $ADDRESS to lo (root needed)" >&2; exit 2; }
fi
WORK=$(mktemp -d /tmp/bench-capture-XXXXXX)
SIM_PID=""
cleanup() { [ -n "$SIM_PID" ] && kill "$SIM_PID" 2>/dev/null; wait 2>/dev/null; rm -rf "$WORK"; }
trap cleanup EXIT INT TERM

"$BM" sim-camera --pattern 1024x768 --address "$ADDRESS" --serial BENCH40 --prerender-exposure 2000 \
  >"$WORK/sim.log" 2>&1 &
SIM_PID=$!
i=0
until grep -q serving "$WORK/sim.log"; do
  i=$((i + 1)); [ $i -gt 100 ] && { echo "sim-camera did not start:" >&2; cat "$WORK/sim.log" >&2; exit 1; }
  sleep 0.1
done

echo "## Lossless rate, 1024x768 Mono8, $FRAMES frames, free run ($(nproc) cores, load $(cut -d' ' -f1 /proc/loadavg))"
echo
echo "| asked fps | achieved fps | lines | ok | incomplete | missing | dropped | lossless | capture CPU s | camera CPU s |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
for R in $RATES; do
  cat >"$WORK/rig.yaml" <<EOF
camera:
  device_id: Blurmatch-SimCam-BENCH40
  pixel_format: Mono8
  width: 1024
  height: 768
  exposure_us: 2000
  frame_rate_hz: $R
  trigger: {mode: off}
trigger: {backend: none}
output: {png_compression: 1}
EOF
  S="$WORK/free-$R"
  cam0=$(awk '{print $14 + $15}' /proc/$SIM_PID/stat)
  /usr/bin/time -f "%U %S" -o "$WORK/time" "$BM" capture --rig "$WORK/rig.yaml" --frames "$FRAMES" --out "$S" \
    >/dev/null 2>"$WORK/capture.err" || true
  cam1=$(awk '{print $14 + $15}' /proc/$SIM_PID/stat)
  j="$S/session.json"
  if [ ! -f "$j" ]; then echo "| $R | capture failed: $(tail -1 "$WORK/capture.err") |"; continue; fi
  jq -r --arg r "$R" --arg cpu "$(tail -n 1 "$WORK/time" | awk '{print $1 + $2}')" \
    --arg cam "$(echo "$cam0 $cam1 $(getconf CLK_TCK)" | awk '{printf "%.1f", ($2 - $1) / $3}')" \
    '.stream_stats as $s | $s.lines as $l
     | "| \($r) | \(($l.total / $s.elapsed_s) * 10 | round / 10) | \($l.total) | \($l.ok) | \($l.incomplete) | \($l.missing) | \($l.dropped) | \(if $l.ok == $l.total then "yes" else "no" end) | \($cpu) | \($cam) |"' "$j"
  rm -rf "$S"
done

echo
echo "## Trigger-to-frame latency, 1024x768 Mono8, sim trigger at 30 Hz, $LATENCY_FRAMES frames"
echo
cat >"$WORK/rig.yaml" <<EOF
camera:
  device_id: Blurmatch-SimCam-BENCH40
  pixel_format: Mono8
  width: 1024
  height: 768
  exposure_us: 2000
  trigger: {mode: on, source: Line1}
trigger: {backend: sim, rate_hz: 30, pulse_width_us: 100}
output: {png_compression: 1}
EOF
"$BM" capture --rig "$WORK/rig.yaml" --frames "$LATENCY_FRAMES" --out "$WORK/trig" >/dev/null 2>"$WORK/capture.err" || true
jq -r '.stream_stats as $s
  | "| measure | count | mean us | stddev us | min us | max us |",
    "| --- | --- | --- | --- | --- | --- |",
    ($s.latency | to_entries[] | "| \(.key) | \(.value.count) | \(.value.mean_us | round) | \(.value.stddev_us | round) | \(.value.min_us | round) | \(.value.max_us | round) |"),
    "",
    "lines \($s.lines.total): \($s.lines.ok) ok, \($s.lines.missing) missing; triggers fired \($s.triggers.fired), matched \($s.triggers.matched)"' \
  "$WORK/trig/session.json"
