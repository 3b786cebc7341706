#!/bin/sh
# The highest rate one or several cameras hold with nothing lost:
# 1024x768 Mono8 simulated cameras on loopback (each its own `blurmatch
# sim-camera`), captured through the production path (Aravis, GVSP, the
# session writer; a rig of several cameras writes a session each), free run
# or fired by the one simulated trigger. Results go to docs/benchmarks.md.
#
#   bench/bench_rig.sh BUILD_DIR CAMERAS free|triggered [RATES]
#
# For each rate of RATES (fps; default "60 100 150 200"): FRAMES frames (3000
# by default) per camera; lossless when every line of every camera is ok.
# Prints a table row per rate: achieved line rate, lines and ok per camera,
# CPU seconds of the capture and of the cameras. Needs jq, root (it adds
# 127.0.0.9N to lo). Ends the cameras it started.
set -eu
BUILD=${1:?usage: bench/bench_rig.sh BUILD_DIR CAMERAS free|triggered [RATES]}
CAMERAS=${2:?CAMERAS: 1, 2, ...}
MODE=${3:?free or triggered}
RATES=${4:-"60 100 150 200"}
FRAMES=${FRAMES:-3000}
BM="$BUILD/bin/blurmatch"
[ -x "$BM" ] || { echo "no $BM (build the blurmatch target)" >&2; exit 2; }
command -v jq >/dev/null || { echo "jq is needed" >&2; exit 2; }
WORK=$(mktemp -d /tmp/bench-rig-XXXXXX)
PIDS=""
cleanup() { for p in $PIDS; do kill "$p" 2>/dev/null; done; wait 2>/dev/null; rm -rf "$WORK"; }
trap cleanup EXIT INT TERM

i=1
while [ $i -le "$CAMERAS" ]; do
  a="127.0.0.9$i"
  ip -4 addr show dev lo | grep -q "inet $a/" || ip addr add "$a/8" dev lo 2>/dev/null ||
    { echo "cannot add $a to lo (root needed)" >&2; exit 2; }
  "$BM" sim-camera --pattern 1024x768 --address "$a" --serial "BENCH9$i" --prerender-exposure 2000 \
    >"$WORK/sim$i.log" 2>&1 &
  PIDS="$PIDS $!"
  n=0
  until grep -q serving "$WORK/sim$i.log"; do
    n=$((n + 1)); [ $n -gt 100 ] && { echo "sim-camera $i did not start" >&2; cat "$WORK/sim$i.log" >&2; exit 1; }
    sleep 0.1
  done
  i=$((i + 1))
done
camcpu() { for p in $PIDS; do awk '{print $14 + $15}' /proc/$p/stat; done | awk -v t="$(getconf CLK_TCK)" '{s += $1} END {printf "%.1f", s / t}'; }

echo "## $CAMERAS camera(s), 1024x768 Mono8, $MODE, $FRAMES frames each ($(nproc) cores, load $(cut -d' ' -f1 /proc/loadavg))"
echo
echo "| asked fps | achieved fps | lines per camera | ok per camera | lossless | capture CPU s | cameras CPU s |"
echo "| --- | --- | --- | --- | --- | --- | --- |"
for R in $RATES; do
  {
    echo "camera:"
    echo "  pixel_format: Mono8"
    echo "  width: 1024"
    echo "  height: 768"
    echo "  exposure_us: 2000"
    if [ "$MODE" = free ]; then
      echo "  frame_rate_hz: $R"
      echo "  trigger: {mode: off}"
      echo "trigger: {backend: none}"
    else
      echo "  trigger: {mode: on, source: Line1}"
      echo "trigger: {backend: sim, rate_hz: $R, pulse_width_us: 100}"
    fi
    echo "output: {png_compression: 1}"
    if [ "$CAMERAS" -gt 1 ]; then
      echo "cameras:"
      i=1
      while [ $i -le "$CAMERAS" ]; do echo "  - {device_id: Blurmatch-SimCam-BENCH9$i}"; i=$((i + 1)); done
    fi
  } >"$WORK/rig.yaml"
  if [ "$CAMERAS" -eq 1 ]; then
    sed -i 's/^camera:$/camera:\n  device_id: Blurmatch-SimCam-BENCH91/' "$WORK/rig.yaml"
  fi
  S="$WORK/out-$R"
  c0=$(camcpu)
  /usr/bin/time -f "%U %S" -o "$WORK/time" "$BM" capture --rig "$WORK/rig.yaml" --frames "$FRAMES" --out "$S" \
    >"$WORK/capture.out" 2>"$WORK/capture.err" || true
  c1=$(camcpu)
  cpu=$(tail -n 1 "$WORK/time" | awk '{print $1 + $2}')  # time says "Command exited ..." first on a non-zero exit
  cams=$(echo "$c0 $c1" | awk '{printf "%.1f", $2 - $1}')
  if [ "$CAMERAS" -eq 1 ]; then sessions="$S"; else sessions=$(find "$S" -mindepth 1 -maxdepth 1 -type d | sort); fi
  lines="" oks="" lossless=yes rate=""
  for d in $sessions; do
    j="$d/session.json"
    [ -f "$j" ] || { lines="$lines failed"; lossless=no; continue; }
    l=$(jq -r '.stream_stats.lines.total' "$j"); o=$(jq -r '.stream_stats.lines.ok' "$j")
    lines="$lines $l"; oks="$oks $o"
    [ "$l" = "$o" ] && [ "$l" -ge "$FRAMES" ] || lossless=no
    [ -n "$rate" ] || rate=$(jq -r '(.stream_stats.lines.total / .stream_stats.elapsed_s) * 10 | round / 10' "$j")
  done
  echo "| $R | $rate |$lines |$oks | $lossless | $cpu | $cams |"
  rm -rf "$S"
done
