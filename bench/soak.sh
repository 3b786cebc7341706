#!/usr/bin/env bash
# Soak: a simulated rig recording for a long time on a busy machine.
#
#   bench/soak.sh BUILD_DIR [options]
#     --cameras N     simulated cameras on the one trigger (default 2)
#     --rate HZ       trigger rate (default 30)
#     --minutes M     how long (default 60)
#     --load K        busy processes competing for the CPUs throughout (default 2)
#     --size WxH      frame size (default 1024x768)
#     --mode capture|run   `capture` (default) or `run --headless` (estimate and
#                     composite every frame, the displayed frames written to live/)
#     --every S       sampling period, seconds (default 5)
#     --out DIR       where the sessions, samples.csv, soak.svg and soak.md go
#                     (default a new /tmp/soak-XXXXXX; kept)
#
# Every S seconds it samples the recording process: RSS (kB), open file
# descriptors, threads, CPU seconds, and the bytes written under the session
# folder(s) (disk rate); at the end it reads each camera's session.json
# (stream_stats: triggers fired and matched, lines ok, strobes matched,
# packets resent and missing) and prints a table, with the growth of each
# resource from the end of the first minute to the end (%), and a plot of the
# samples (soak.svg, one panel per resource). Needs jq, root (it adds
# 127.0.0.6N to lo). Ends the cameras and busy loops it started.
set -euo pipefail
BUILD=${1:?usage: bench/soak.sh BUILD_DIR [--cameras N] [--rate HZ] [--minutes M] [--load K] [--mode capture|run] [--out DIR]}
shift
CAMERAS=2 RATE=30 MINUTES=60 LOAD=2 SIZE=1024x768 MODE=capture EVERY=5 OUT=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --cameras) CAMERAS=$2; shift 2 ;;
    --rate) RATE=$2; shift 2 ;;
    --minutes) MINUTES=$2; shift 2 ;;
    --load) LOAD=$2; shift 2 ;;
    --size) SIZE=$2; shift 2 ;;
    --mode) MODE=$2; shift 2 ;;
    --every) EVERY=$2; shift 2 ;;
    --out) OUT=$2; shift 2 ;;
    *) echo "soak: unknown option $1 (see the header of $0)" >&2; exit 2 ;;
  esac
done
for v in CAMERAS RATE LOAD EVERY; do
  [[ ${!v} =~ ^[0-9]+$ && ${!v} -gt 0 || ( $v == LOAD && ${!v} == 0 ) ]] ||
    { echo "soak: --${v,,} takes a positive whole number, not \"${!v}\"" >&2; exit 2; }
done
[[ $MINUTES =~ ^[0-9]+([.][0-9]+)?$ ]] || { echo "soak: --minutes takes a number, not \"$MINUTES\"" >&2; exit 2; }
[[ $SIZE =~ ^([0-9]+)x([0-9]+)$ ]] || { echo "soak: --size takes WxH, not \"$SIZE\"" >&2; exit 2; }
W=${BASH_REMATCH[1]} H=${BASH_REMATCH[2]}
[[ $MODE == capture || $MODE == run ]] || { echo "soak: --mode is capture or run, not \"$MODE\"" >&2; exit 2; }
[[ $MODE == capture || $CAMERAS -eq 1 ]] || { echo "soak: --mode run records one camera (--cameras 1)" >&2; exit 2; }
BM="$BUILD/bin/blurmatch"
[[ -x $BM ]] || { echo "soak: no $BM (build the blurmatch target)" >&2; exit 2; }
command -v jq >/dev/null || { echo "soak: jq is needed (apt-get install jq)" >&2; exit 2; }
if [[ -z $OUT ]]; then OUT=$(mktemp -d /tmp/soak-XXXXXX); else mkdir -p "$OUT"; fi
[[ -z $(ls -A "$OUT") ]] || { echo "soak: $OUT is not empty (give a new folder)" >&2; exit 2; }

PIDS=() LOADPIDS=() REC=""
cleanup() {
  # The recording first (it ends its session cleanly on SIGTERM), then the cameras.
  if [[ -n $REC ]]; then kill "$REC" 2>/dev/null && wait "$REC" 2>/dev/null || true; fi
  for p in "${LOADPIDS[@]}" "${PIDS[@]}"; do kill "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

for ((i = 1; i <= CAMERAS; ++i)); do
  a="127.0.0.6$i"
  ip -4 addr show dev lo | grep -q "inet $a/" || ip addr add "$a/8" dev lo 2>/dev/null ||
    { echo "soak: cannot add $a to lo (root needed)" >&2; exit 2; }
  "$BM" sim-camera --pattern "${W}x${H}" --address "$a" --serial "SOAK6$i" --prerender-exposure 2000 \
    >"$OUT/sim$i.log" 2>&1 &
  PIDS+=($!)
  for ((n = 0; n <= 100; ++n)); do grep -q serving "$OUT/sim$i.log" && break; sleep 0.1; done
  grep -q serving "$OUT/sim$i.log" || { echo "soak: sim-camera $i did not start:" >&2; cat "$OUT/sim$i.log" >&2; exit 1; }
done

{
  echo "camera:"
  echo "  pixel_format: Mono8"
  echo "  width: $W"
  echo "  height: $H"
  echo "  exposure_us: 2000"
  echo "  trigger: {mode: on, source: Line1}"
  [[ $CAMERAS -gt 1 ]] || echo "  device_id: Blurmatch-SimCam-SOAK61"
  echo "trigger: {backend: sim, rate_hz: $RATE, pulse_width_us: 100, strobe_line: 5$([[ $CAMERAS -gt 1 ]] && echo ", strobe_camera: Blurmatch-SimCam-SOAK61")}"
  echo "output: {png_compression: 1}"
  if [[ $CAMERAS -gt 1 ]]; then
    echo "cameras:"
    for ((i = 1; i <= CAMERAS; ++i)); do echo "  - {device_id: Blurmatch-SimCam-SOAK6$i}"; done
  fi
} >"$OUT/rig.yaml"

for ((k = 0; k < LOAD; ++k)); do
  (while :; do :; done) &
  LOADPIDS+=($!)
done

SECONDS_TOTAL=$(awk -v m="$MINUTES" 'BEGIN { printf "%d", m * 60 }')
if [[ $MODE == capture ]]; then
  "$BM" capture --rig "$OUT/rig.yaml" --duration "$SECONDS_TOTAL" --out "$OUT/session" >"$OUT/record.out" 2>"$OUT/record.err" &
else
  "$BM" run --rig "$OUT/rig.yaml" --headless --duration "$SECONDS_TOTAL" --out "$OUT/run" >"$OUT/record.out" 2>"$OUT/record.err" &
fi
REC=$!
TCK=$(getconf CLK_TCK)
echo "t_s,rss_kb,fds,threads,cpu_s,written_bytes" >"$OUT/samples.csv"
echo "soak: $MODE, $CAMERAS camera(s) ${W}x${H} at $RATE Hz for $MINUTES min, $LOAD busy loop(s); samples every $EVERY s in $OUT/samples.csv" >&2
start=$(date +%s.%N)
while kill -0 "$REC" 2>/dev/null; do
  t=$(awk -v s="$start" -v n="$(date +%s.%N)" 'BEGIN { printf "%.1f", n - s }')
  rss=$(awk '/^VmRSS:/ { print $2 }' "/proc/$REC/status" 2>/dev/null || echo "")
  thr=$(awk '/^Threads:/ { print $2 }' "/proc/$REC/status" 2>/dev/null || echo "")
  fds=$( (ls "/proc/$REC/fd" 2>/dev/null || true) | wc -l)
  cpu=$(awk -v t="$TCK" '{ printf "%.1f", ($14 + $15) / t }' "/proc/$REC/stat" 2>/dev/null || echo "")
  bytes=$( (du -sb "$OUT/session" "$OUT/run" 2>/dev/null || true) | awk '{ s += $1 } END { print s + 0 }')
  [[ -n $rss ]] && echo "$t,$rss,$fds,$thr,$cpu,$bytes" >>"$OUT/samples.csv"
  printf '\rsoak: %6.0f s of %d  rss %s kB  fds %s  threads %s  written %s MB   ' "$t" "$SECONDS_TOTAL" "$rss" "$fds" "$thr" \
    "$((bytes / 1000000))" >&2
  sleep "$EVERY"
done
rc=0
wait "$REC" || rc=$?
REC=""
# The cameras end as on Ctrl-C, printing what they served.
for p in "${PIDS[@]}"; do kill -INT "$p" 2>/dev/null || true; done
for p in "${PIDS[@]}"; do wait "$p" 2>/dev/null || true; done
PIDS=()
echo >&2
echo "soak: the recording exited $rc" >&2

# Growth from the first sample past 60 s (the working set is in by then) to the
# last; the disk rate over the whole run.
growth() {  # column
  awk -F, -v c="$1" 'NR > 1 && $1 >= 60 && first == "" { first = $c } NR > 1 { last = $c }
    END { if (first == "" || first == 0) print "n/a"; else printf "%+.2f %% (%s -> %s)", 100 * (last - first) / first, first, last }' \
    "$OUT/samples.csv"
}
sessions=()
if [[ $MODE == run ]]; then sessions=("$OUT/run/session");
elif [[ $CAMERAS -eq 1 ]]; then sessions=("$OUT/session");
else while IFS= read -r d; do sessions+=("$d"); done < <(find "$OUT/session" -mindepth 1 -maxdepth 1 -type d | sort); fi
{
  echo "## Soak: $MODE, $CAMERAS camera(s) ${W}x${H} Mono8 at $RATE Hz, $MINUTES min, $LOAD busy loop(s)"
  echo
  echo "Command: \`bench/soak.sh $BUILD --cameras $CAMERAS --rate $RATE --minutes $MINUTES --load $LOAD --mode $MODE\`;"
  echo "$(nproc) cores, $(awk '/MemTotal/ { printf "%.0f GiB", $2 / 1048576 }' /proc/meminfo), $(date -u +%Y-%m-%d); exit $rc."
  echo
  echo "| camera | triggers fired | matched | lines | ok | strobes received | matched | resent packets | missing packets |"
  echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"
  for s in "${sessions[@]}"; do
    j="$s/session.json"
    if [[ -f $j ]]; then
      jq -r --arg n "$(basename "$s")" '.stream_stats as $x | "| \($n) | \($x.triggers.fired) | \($x.triggers.matched) | \($x.lines.total) | \($x.lines.ok) | \($x.strobes.received) | \($x.strobes.matched) | \($x.resent_packets) | \($x.missing_packets) |"' "$j"
    else
      echo "| $(basename "$s") | no session.json | | | | | | | |"
    fi
  done
  echo
  echo "The simulated cameras' own count (a trigger the camera could not serve in time is an overrun,"
  echo "as on a real camera triggered beyond its rate; those lines are \`missing\` in the session):"
  echo
  for ((i = 1; i <= CAMERAS; ++i)); do echo "- SOAK6$i: $(grep '^served' "$OUT/sim$i.log" 2>/dev/null || echo "still serving")"; done
  echo
  echo "| resource | growth after the first minute |"
  echo "| --- | --- |"
  echo "| RSS (kB) | $(growth 2) |"
  echo "| open descriptors | $(growth 3) |"
  echo "| threads | $(growth 4) |"
  awk -F, 'NR == 2 { t0 = $1; b0 = $6 } NR > 1 { t = $1; b = $6 } END { if (t > t0) printf "\nDisk: %.1f MB/s written on average (%.0f MB in %.0f s).\n", (b - b0) / (t - t0) / 1e6, b / 1e6, t }' "$OUT/samples.csv"
} | tee "$OUT/soak.md"

# The plot: one panel per resource against time, drawn from samples.csv.
awk -F, -v title="soak: $MODE, $CAMERAS x ${W}x${H} at $RATE Hz, $LOAD busy" '
  NR == 1 { next }
  { n++; t[n] = $1; for (c = 2; c <= 6; ++c) v[c, n] = (c == 6 ? $6 / 1e6 : $c) }
  END {
    split("RSS (kB),open descriptors,threads,CPU (s),written (MB)", name, ",")
    W = 720; PH = 140; M = 60; H = 30 + 5 * (PH + 30)
    printf "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%d\" height=\"%d\" font-family=\"sans-serif\" font-size=\"11\">\n", W, H
    printf "<rect width=\"100%%\" height=\"100%%\" fill=\"white\"/><text x=\"%d\" y=\"18\" font-size=\"13\">%s</text>\n", M, title
    tmax = (n > 0 ? t[n] : 1); if (tmax <= 0) tmax = 1
    for (c = 2; c <= 6; ++c) {
      y0 = 30 + (c - 2) * (PH + 30); lo = 1e300; hi = -1e300
      for (i = 1; i <= n; ++i) { if (v[c, i] < lo) lo = v[c, i]; if (v[c, i] > hi) hi = v[c, i] }
      if (n == 0) { lo = 0; hi = 1 }
      if (hi - lo < 1e-9) { hi = lo + 1; lo = lo - 1 }
      printf "<text x=\"%d\" y=\"%d\">%s: %g .. %g</text>\n", M, y0 + 12, name[c - 1], lo, hi
      printf "<rect x=\"%d\" y=\"%d\" width=\"%d\" height=\"%d\" fill=\"none\" stroke=\"#999\"/>\n", M, y0 + 18, W - 2 * M, PH - 18
      printf "<polyline fill=\"none\" stroke=\"#2060c0\" stroke-width=\"1.5\" points=\""
      for (i = 1; i <= n; ++i)
        printf "%.1f,%.1f ", M + (W - 2 * M) * t[i] / tmax, y0 + PH - 2 - (PH - 22) * (v[c, i] - lo) / (hi - lo)
      printf "\"/>\n"
    }
    printf "<text x=\"%d\" y=\"%d\">time 0 .. %.0f s</text>\n</svg>\n", M, H - 8, tmax
  }' "$OUT/samples.csv" >"$OUT/soak.svg"
echo "soak: table $OUT/soak.md, plot $OUT/soak.svg, samples $OUT/samples.csv" >&2
exit "$rc"
