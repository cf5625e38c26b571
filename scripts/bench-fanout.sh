#!/usr/bin/env bash
# scripts/bench-fanout.sh: the master's egress per frame on a local farm of many one-thread
# workers (for bytes, not speed: they share this machine's cores), and the job's time. Prints a
# table, no pass/fail: per build, the job's wall time, the bytes to workers per frame and per
# frame and worker (summed over the master's per-frame log lines of the job), and the whole
# FRAMEs and FRAME_DELTAs sent per frame; the job time is wall clock and the farm's CPU time.
#
# usage: scripts/bench-fanout.sh
# environment: FANOUT_WORKERS=N (default 16), FANOUT_REPS=N (runs per build, interleaved; the
#   table gives the median job and CPU times and the mean bytes; default 3), FANOUT_SIZE=WxH (default
#   160x120), FANOUT_TILE=N (the master's --tile, default 32: 160x120 is then 20 tiles, more than
#   the workers, as a big frame is on a big farm), FANOUT_FRAMES=A-B (default 37-48),
#   BENCH_BEFORE=DIR (another build's bin/, e.g. an older commit's: its row too).
# The scene: 12,000 living particles (gas.rate 3000, the kernels scaled down to match), history 5,
# about 60,000 points (720 KB) a frame.
set -euo pipefail
case ${1:-} in
  '') ;;
  -h|--help) awk 'NR > 1 && !/^#/ {exit} NR > 1 {sub(/^# ?/, ""); print}' "$0"; exit 0 ;;
  *) echo "bench-fanout: unknown argument '$1' (it takes none; see --help)" >&2; exit 2 ;;
esac
cd "$(dirname "${BASH_SOURCE[0]}")/.."
nw=${FANOUT_WORKERS:-16}
reps=${FANOUT_REPS:-3}
size=${FANOUT_SIZE:-160x120}
tile=${FANOUT_TILE:-32}
frames=${FANOUT_FRAMES:-37-48}
bins=("$(pwd)/bin")
[ -z "${BENCH_BEFORE:-}" ] || bins+=("$(cd "$BENCH_BEFORE" && pwd)")
for b in "${bins[@]}"; do
  [ -x "$b/stf" ] || { echo "bench-fanout: no executable $b/stf" >&2; exit 1; }
done
S=(--set gas.rate=3000 --set gas.R=0.054 --set gas.rp=0.0215 --set gas.k2=258 --set gas.tau=0.86
   --set render.step=0.06 --set "image.width=${size%x*}" --set "image.height=${size#*x}"
   --set render.spp=1 --set gas.history=5)
tmp=$(mktemp -d "${TMPDIR:-/tmp}/stf-fanout.XXXXXX")
trap 'rm -rf "$tmp"' EXIT

# one BIN N: a job on a fresh local farm; appends "seconds bytes frames full deltas cpu" to
# $tmp/N (cpu: user + sys of the master, the workers and the client, which share the cores).
one() {
  local out TIMEFORMAT='%U %S' rc=0
  { time WORKERS=$nw THREADS=1 KEEP_LOGS=1 TMPDIR=$tmp STF_BIN=$1 MASTER_ARGS="--tile $tile" timeout 900 \
    scripts/local-farm.sh --frames "$frames" "${S[@]}" --out "$tmp/o$2_%04d.exr" \
    >/dev/null 2>"$tmp/farm.err" || rc=$?; } 2>"$tmp/cpu"
  out=$(cat "$tmp/farm.err")
  [ "$rc" = 0 ] || { echo "$out" >&2; echo "bench-fanout: the local farm failed" >&2; exit 1; }
  local secs dir cpu
  secs=$(sed -n 's/^local-farm: job took \([0-9.]*\) s.*/\1/p' <<<"$out")
  cpu=$(awk '{print $1 + $2}' "$tmp/cpu")
  dir=$(sed -n 's/^local-farm: logs kept in //p' <<<"$out")
  # Protocol 5's line has no "sets sent" counts: a FRAME then went to every worker per frame.
  grep -E 'job 1 frame [0-9]+: .* bytes to workers' "$dir/master.log" | awk -v s="$secs" -v c="$cpu" '
    { for (i = 1; i <= NF; i++) {
        if ($(i + 1) == "bytes" && $(i + 2) == "to") b += $i
        if ($(i + 1) == "FRAME," ) f += $i
        if ($(i + 1) == "FRAME_DELTA") d += $i } ; n++ }
    END { printf "%s %d %d %d %d %s\n", s, b, n, f, d, c }' >>"$tmp/$2"
  rm -rf "$dir" "$tmp"/o"$2"_*.exr
}

echo "== fan-out: $nw one-thread workers, frames $frames at $size in tiles of $tile, 1 spp, 12k particles," \
  "history 5; $reps interleaved run(s) per build (median time, mean bytes)"
for r in $(seq "$reps"); do
  for i in "${!bins[@]}"; do one "${bins[$i]}" "$i"; done
done
printf '%-36s %8s %8s %12s %11s %7s %7s\n' build "job s" "CPU s" "bytes/frame" "per worker" \
  FRAMEs DELTAs
# median COLUMN FILE
median() { sort -n -k"$1" "$2" | awk -v k="$1" '{ v[NR] = $k } END { print NR % 2 ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
for i in "${!bins[@]}"; do
  awk -v nw="$nw" -v name="${bins[$i]}" -v t="$(median 1 "$tmp/$i")" -v c="$(median 6 "$tmp/$i")" '
    { b += $2; n += $3; f += $4; d += $5 }
    END { printf "%-36s %8.2f %8.2f %12.0f %11.0f %7.2f %7.2f\n", name, t, c, b / n, b / n / nw, f / n, d / n }' "$tmp/$i"
done
echo "(bytes: the master's \"bytes to workers\" over the job's per-frame lines, per frame; FRAMEs and" \
  "DELTAs: sets sent per frame, from the lines' \"sets sent\" counts, 0 for a build whose lines have none)"
