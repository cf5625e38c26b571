#!/usr/bin/env bash
# scripts/bench.sh: what `make bench` runs: prints a table of figures (no pass/fail): a 1M-point
# VDB cache frame read against binary PLY, the kd-tree
# against brute force and nanoflann, the renderer's frame-time table, the farm's scaling from
# bin/stf render to 1 and 2 one-thread workers and to one worker on all cores, the bytes the
# master sends per frame, the master's intake rate of tiny tile results, and the scale table
# (frame 48 from 600 to 3M particles: time, the dynamics' share, RSS, FRAME bytes).
#
# usage: BUILD=build/release scripts/bench.sh       (about 7 minutes on 2 cores; BENCH_REPS=2: 12)
# The frame-time table runs each setting BENCH_FRAME_REPS times (default 3), interleaved.
# The kd-tree's figures are the best of 5 runs in thread CPU time (tests/bench_kdtree.cpp);
# `bench_kdtree --knn` prints its kNN table alone.
# environment: BUILD (where tests/bench_kdtree is, default build/release),
#   BENCH_QUICK=1 (kd-tree only up to 100k points, not 1M), BENCH_REPS=N (scaling runs per setting, the
#   fastest counts; default 1), SCALE_FRAMES=A-B (default 1-48, the default animation),
#   BENCH_BEFORE=DIR (another build's bin/: its frame-time table too, interleaved with the
#   first BENCH_BEFORE_REPS (default 1) of this build's repetitions; at commit 48bd17f a frame
#   takes 15-60 s, which adds about 2.5 minutes a repetition),
#   BENCH_ONLY=frame, scale, mesh or vdb (that table alone; vdb: the particle-file read, a
#   1M-point VDB frame against the same points as binary PLY, BENCH_VDB_POINTS=N for another N),
#   SCALE_RATES="R..." (the scale table's gas.rate rows, default 30 300 3000 30000 150000: 600
#   to 3M points in frame 48).
# Timings are wall clock on a shared machine: compare them as ratios within one run.
set -euo pipefail

case ${1:-} in
  '') ;;
  -h|--help) awk 'NR > 1 && !/^#/ {exit} NR > 1 {sub(/^# ?/, ""); print}' "$0"; exit 0 ;;
  *) echo "bench: unknown argument '$1' (it takes none; see scripts/bench.sh --help)" >&2; exit 2 ;;
esac
cd "$(dirname "${BASH_SOURCE[0]}")/.."
build=${BUILD:-build/release}
reps=${BENCH_REPS:-1}
freps=${BENCH_FRAME_REPS:-3}
scale_frames=${SCALE_FRAMES:-1-48}
for p in bin/stf bin/stf-master bin/stf-worker "$build/tests/bench_kdtree" "$build/tests/bench_vdb" \
         "$build/tests/vdb_write"; do
  [ -x "$p" ] || { echo "bench: $p is not built (make bench builds it)" >&2; exit 1; }
done

tmp=$(mktemp -d "${TMPDIR:-/tmp}/stf-bench.XXXXXX")
child=
# Children run in the background so that a signal reaches this trap at once and stops them;
# scripts/local-farm.sh stops its own master and workers on SIGTERM.
# shellcheck disable=SC2317  # called from traps
on_signal() {
  if [ -n "$child" ]; then kill -TERM "$child" 2>/dev/null || true; wait "$child" 2>/dev/null || true; fi
  exit 143
}
trap on_signal INT TERM
trap 'rm -rf "$tmp"' EXIT
run() {  # run CMD...: runs CMD (bounded to 10 min) in the background and waits for it
  timeout 600 "$@" &
  child=$!
  local rc=0
  wait "$child" || rc=$?
  child=
  return $rc
}
now() { date +%s.%N; }
calc() { awk "BEGIN { printf \"$1\", $2 }"; }

# Seconds of one local-farm job, from its "job took S s" line.
farm_time() {  # farm_time WORKERS MASTER_ARGS WORKER_ARGS SUBMIT_ARGS...
  local w=$1 margs=$2 wargs=$3
  shift 3
  if ! WORKERS=$w MASTER_ARGS=$margs WORKER_ARGS=$wargs TMPDIR=$tmp \
    run scripts/local-farm.sh "$@" >"$tmp/farm.out" 2>"$tmp/farm.err"; then
    cat "$tmp/farm.out" "$tmp/farm.err" >&2
    echo "bench: local farm failed" >&2
    exit 1
  fi
  sed -n 's/^local-farm: job took \([0-9.]*\) s.*/\1/p' "$tmp/farm.err"
}

only=${BENCH_ONLY:-}
case $only in
  ''|frame|scale|mesh|vdb) ;;
  *) echo "bench: BENCH_ONLY=$only: expected frame, scale, mesh or vdb" >&2; exit 2 ;;
esac
# Particle caches: a 1M-point frame of OpenVDB points (Blosc, P vec3s, int32 id, as Houdini
# writes them; tests/vdb_write.cpp) read by gas.source = files, against the same points as
# binary PLY.
if [ -z "$only" ] || [ "$only" = vdb ]; then
  n=${BENCH_VDB_POINTS:-1000000}
  echo "== particle files: $n points as VDB points and as binary PLY: $build/tests/bench_vdb"
  run "$build/tests/vdb_write" gen "$n" 1 "$tmp/points.vdb" >/dev/null
  run "$build/tests/bench_vdb" "$tmp/points.vdb"
  rm -f "$tmp/points.vdb" "$tmp/points.vdb.ply"
  echo
fi
[ "$only" != vdb ] || exit 0

if [ -z "$only" ]; then
  echo "== kd-tree (worker/kdtree.c) against brute force and nanoflann: $build/tests/bench_kdtree" \
    "$([ "${BENCH_QUICK:-0}" = 1 ] && echo --quick)"
  if [ "${BENCH_QUICK:-0}" = 1 ]; then run "$build/tests/bench_kdtree" --quick; else run "$build/tests/bench_kdtree"; fi
  echo
fi

fw=640 fh=480 fspp=16
bins=(bin)
if [ -n "${BENCH_BEFORE:-}" ]; then
  [ -x "$BENCH_BEFORE/stf" ] || { echo "bench: BENCH_BEFORE=$BENCH_BEFORE holds no executable stf" >&2; exit 1; }
  bins+=("$BENCH_BEFORE")
fi
ncores=$(nproc)

# The cost of a mesh: the default frame (frame 48, 320x240, 8 spp, one thread) with and without
# a sphere of 100,000 triangles in view beside the teepee (generated here), fastest of freps
# interleaved runs each, in frame s and CPU s.
if [ -z "$only" ] || [ "$only" = mesh ]; then
  awk -v nu=250 -v nv=201 -v r=0.6 'BEGIN {
    pi = atan2(0, -1)
    print "v 0 " r " 0"; print "v 0 " (-r) " 0"
    for (j = 1; j < nv; j++) for (i = 0; i < nu; i++) {
      th = pi * j / nv; ph = 2 * pi * i / nu
      printf "v %.7g %.7g %.7g\n", r * sin(th) * cos(ph), r * cos(th), r * sin(th) * sin(ph)
    }
    for (j = 1; j < nv; j++) for (i = 0; i < nu; i++) {
      a = 3 + (j - 1) * nu + i; b = 3 + (j - 1) * nu + (i + 1) % nu
      if (j == 1) printf "f 1 %d %d\n", b, a
      else { c = a - nu; d = b - nu; printf "f %d %d %d\nf %d %d %d\n", c, d, b, c, b, a }
      if (j == nv - 1) printf "f 2 %d %d\n", a, b
    }
  }' >"$tmp/sphere.obj"
  ntri=$(grep -c '^f ' "$tmp/sphere.obj")
  echo "== a mesh in view: stf render --frames 48 --threads 1 [--set mesh.file=sphere.obj (a sphere of $ntri" \
    "triangles) --set mesh.position=-1.7,0.6,1], fastest of $freps interleaved run(s)"
  declare -A mbest mcpu
  for rep in $(seq "$freps"); do
    for with in 0 1; do
      margs=()
      [ "$with" = 0 ] || margs=(--set "mesh.file=$tmp/sphere.obj" --set mesh.position=-1.7,0.6,1)
      TIMEFORMAT=%U+%S
      cpu=$( { time run bin/stf render --frames 48 --threads 1 "${margs[@]}" --out "$tmp/mesh_%04d.exr" \
        2>"$tmp/mesh.err" >/dev/null; } 2>&1 | tail -1)
      cpu=$(calc '%.2f' "$cpu")
      t=$(sed -n 's/^frame 48: \([0-9.]*\) s,.*/\1/p' "$tmp/mesh.err")
      if [ -z "${mbest[$with]:-}" ] || awk "BEGIN {exit !($t < ${mbest[$with]})}"; then mbest[$with]=$t; fi
      if [ -z "${mcpu[$with]:-}" ] || awk "BEGIN {exit !($cpu < ${mcpu[$with]})}"; then mcpu[$with]=$cpu; fi
    done
  done
  printf '  %-28s %9s %9s\n' "" "frame s" "CPU s"
  printf '  %-28s %9s %9s\n' "without the mesh" "${mbest[0]}" "${mcpu[0]}"
  printf '  %-28s %9s %9s\n' "with $ntri triangles" "${mbest[1]}" "${mcpu[1]}"
  printf '  %-28s %9s %9s   (target <= 1.3)\n' "with / without" "$(calc '%.3f' "${mbest[1]} / ${mbest[0]}")" \
    "$(calc '%.3f' "${mcpu[1]} / ${mcpu[0]}")"
  echo
fi
# The frame-time table: the default frame 48 at 640x480, 16 spp, for each transmittance mode,
# gas.history 1 and 5, one thread and all of them (when bin/stf render has --threads). With
# BENCH_BEFORE=DIR (the bin/ of another build, e.g. an older commit's worktree), the same
# settings also run with DIR/stf, interleaved with this build's, and the table shows both.
if [ -z "$only" ] || [ "$only" = frame ]; then
echo "== frame time: stf render --frames 48 --set image.width=$fw --set image.height=$fh" \
  "--set render.spp=$fspp [--set render.transmittance=M --set gas.history=H --threads N]," \
  "fastest of $freps interleaved run(s); 'frame s' is the frame's wall time, 'CPU s' the process's user + sys"
declare -A has_threads
for b in "${bins[@]}"; do
  has_threads[$b]=0
  "$b/stf" render --help 2>&1 | grep -q -- '--threads' && has_threads[$b]=1
done
# The repetitions are interleaved (every setting of every build once, then again), so that a
# burst of load from elsewhere touches every setting alike; each setting keeps its fastest
# frame and, apart, its least CPU time.
declare -A best best_cpu best_line
configs=()
for mode in analytic cylinder; do
  for hist in 1 5; do
    for thr in 1 all; do configs+=("$mode:$hist:$thr"); done
  done
done
before_reps=${BENCH_BEFORE_REPS:-1}
for rep in $(seq "$freps"); do
  for c in "${configs[@]}"; do
    IFS=: read -r mode hist thr <<<"$c"
    for b in "${bins[@]}"; do
      [ "$b" = bin ] || [ "$rep" -le "$before_reps" ] || continue
      targs=()
      if [ "$thr" = all ]; then
        [ "${has_threads[$b]}" = 1 ] || continue
        targs=(--threads "$ncores")
      elif [ "${has_threads[$b]}" = 1 ]; then
        targs=(--threads 1)
      fi
      TIMEFORMAT=%U+%S
      cpu=$( { time run "$b/stf" render --frames 48 --set image.width=$fw --set image.height=$fh \
        --set render.spp=$fspp --set render.transmittance=$mode --set gas.history=$hist "${targs[@]}" \
        --out "$tmp/ft_%04d.exr" 2>"$tmp/ft.err" >/dev/null; } 2>&1 | tail -1)
      cpu=$(calc '%.2f' "$cpu")
      line=$(grep '^frame 48:' "$tmp/ft.err")
      t=$(sed -n 's/^frame 48: \([0-9.]*\) s,.*/\1/p' <<<"$line")
      k="$b|$c"
      if [ -z "${best[$k]:-}" ] || awk "BEGIN {exit !($t < ${best[$k]})}"; then
        best[$k]=$t best_line[$k]=$line
      fi
      if [ -z "${best_cpu[$k]:-}" ] || awk "BEGIN {exit !($cpu < ${best_cpu[$k]})}"; then best_cpu[$k]=$cpu; fi
    done
  done
done
for b in "${bins[@]}"; do
  if [ "${#bins[@]}" -gt 1 ]; then
    if [ "$b" = bin ]; then echo "  this build (bin/stf):"; else echo "  before ($b/stf):"; fi
  fi
  printf '  %-9s %-7s %-7s %9s %9s %11s %18s\n' mode history threads "frame s" "CPU s" "samples/s" "searches/sample"
  for c in "${configs[@]}"; do
    IFS=: read -r mode hist thr <<<"$c"
    k="$b|$c"
    if [ -z "${best[$k]:-}" ]; then
      printf '  %-9s %-7s %-7s %9s\n' "$mode" "$hist" "$ncores" "($b/stf render has no --threads)"
      continue
    fi
    l=${best_line[$k]}
    sps=$(sed -n 's/.* \([0-9]*\) samples\/s.*/\1/p' <<<"$l")
    knn=$(sed -n 's/.* \([0-9]*\) kNN.*/\1/p' <<<"$l")
    cyl=$(sed -n 's/.* \([0-9]*\) \(cylinder\|range\) searches.*/\1/p' <<<"$l")   # older builds say cylinder
    printf '  %-9s %-7s %-7s %9s %9s %11s %18s\n' "$mode" "$hist" "${thr/all/$ncores}" "${best[$k]}" \
      "${best_cpu[$k]}" "$sps" "$(calc '%.3f' "($knn + $cyl) / ($fw * $fh * $fspp)")"
  done
  # The ratios the issue sets targets for, from the table above at one thread: of the CPU s
  # column, which includes the start-up that every setting pays alike (about 0.25 s, most of it
  # loading OpenImageIO beside the render), and of the frame s column, which at one thread is
  # the render's own CPU time on a core of its own (the load runs on the other core).
  printf '  %-44s %-12s %s\n' "one thread" "CPU s" "frame s"
  for h in 1 5; do
    printf '  %-44s %-12s %s   (target <= 1.3)\n' "analytic / cylinder, history $h" \
      "$(calc '%.3f' "${best_cpu[$b|analytic:$h:1]} / ${best_cpu[$b|cylinder:$h:1]}")" \
      "$(calc '%.3f' "${best[$b|analytic:$h:1]} / ${best[$b|cylinder:$h:1]}")"
  done
  for m in analytic cylinder; do
    printf '  %-44s %-12s %s   (target <= 1.10)\n' "history 5 / history 1, $m" \
      "$(calc '%.3f' "${best_cpu[$b|$m:5:1]} / ${best_cpu[$b|$m:1:1]}")" \
      "$(calc '%.3f' "${best[$b|$m:5:1]} / ${best[$b|$m:1:1]}")"
  done
done
if [ "${#bins[@]}" -gt 1 ]; then
  b=${bins[1]}
  echo "  before / this build, fastest frame s (and CPU s), same setting ($before_reps run(s) of the before build); 'all' threads compared to"
  echo "  the before build's one thread when it has no --threads:"
  for c in "${configs[@]}"; do
    IFS=: read -r mode hist thr <<<"$c"
    kb="$b|$c"
    [ -n "${best[$kb]:-}" ] || kb="$b|$mode:$hist:1"
    printf '  %-9s %-7s %-7s %9s (%s)\n' "$mode" "$hist" "${thr/all/$ncores}" \
      "$(calc '%.2f' "${best[$kb]} / ${best[bin|$c]}")" "$(calc '%.2f' "${best_cpu[$kb]} / ${best_cpu[bin|$c]}")"
  done
fi
echo "  (searches = eq. 4 estimates + range searches: eye, light and shadow; CPU s includes start-up)"
echo
fi

if [ -z "$only" ] || [ "$only" = scale ]; then
# The scale table: frame 48 at N particles. gas.rate sets N (history 5 x lifetime 4 s x rate
# points); R, rp and render.step scale as N^(-1/3), k2 as N^(2/3) and tau as N^(-1/3) from the
# default scene (rate 30), so that the smoke keeps its look: scenes/dense.ini is the rate-30000
# row written out. stf render runs on every core; the farm row is a master and one worker on
# every core, whose peak RSS (VmHWM) is read when the job is done, and the bytes the master
# sent for the frame (its log line: JOB, FRAME, TILEs, heartbeats) go to that one worker.
scale_sets() {  # scale_sets RATE: the --set arguments of that row
  awk -v r="$1" 'BEGIN { f = r / 30; c = f ^ (-1 / 3)
    printf "--set gas.rate=%s --set gas.R=%.6g --set gas.rp=%.6g --set render.step=%.6g --set gas.k2=%.6g --set gas.tau=%.6g",
      r, 0.25 * c, 0.1 * c, 0.28 * c, 12 * f ^ (2 / 3), 4 * c }'
}
# scale_farm RATE: "BYTES MASTER_KB WORKER_KB" of a one-frame job on a fresh farm
scale_farm() {
  local ep="ipc://$tmp/sc.sock" m w line sent mk wk
  # shellcheck disable=SC2046  # scale_sets gives separate words
  bin/stf-master --bind "$ep" --state :memory: --out-root "$tmp" >"$tmp/sc.log" 2>&1 & m=$!
  bin/stf-worker --connect "$ep" >/dev/null 2>&1 & w=$!
  # shellcheck disable=SC2046
  timeout 900 bin/stf submit --master "$ep" --frames 48 $(scale_sets "$1") --out "$tmp/sc_%04d.exr" \
    --wait >/dev/null 2>&1 || true
  mk=$(awk '/^VmHWM/ {print $2}' "/proc/$m/status" 2>/dev/null || echo '?')
  wk=$(awk '/^VmHWM/ {print $2}' "/proc/$w/status" 2>/dev/null || echo '?')
  kill -TERM "$m" "$w" 2>/dev/null || true
  wait "$m" "$w" 2>/dev/null || true
  line=$(grep 'frame 48:' "$tmp/sc.log" || true)
  sent=$(sed -n 's/.* \([0-9]*\) bytes to workers and .*/\1/p' <<<"$line")
  echo "${sent:-?} ${mk:-?} ${wk:-?}"
}
scale_rates=${SCALE_RATES:-30 300 3000 30000 150000}
echo "== scale: frame 48 at N particles (gas.rate, kernels scaled with N; scenes/dense.ini is rate 30000)," \
  "stf render --threads $ncores; 'dyn' is the share of the frame in dynamics; RSS peak MB of a"\
  "one-worker farm; FRAME bytes the master sent its worker for the frame"
printf '  %-8s %9s %-7s %8s %8s %6s %9s %9s %11s\n' rate points build "frame s" "CPU s" dyn \
  "master MB" "worker MB" "FRAME B/w"
for rate in $scale_rates; do
  for b in "${bins[@]}"; do
    TIMEFORMAT=%U+%S
    # shellcheck disable=SC2046
    cpu=$( { time run "$b/stf" render --frames 48 $(scale_sets "$rate") --threads "$ncores" \
      --out "$tmp/sc_%04d.exr" 2>"$tmp/sc.err" >/dev/null; } 2>&1 | tail -1)
    line=$(grep '^frame 48:' "$tmp/sc.err" || true)
    t=$(sed -n 's/^frame 48: \([0-9.]*\) s,.*/\1/p' <<<"$line")
    n=$(sed -n 's/.* \([0-9]*\) particles,.*/\1/p' <<<"$line")
    dyn=$(sed -n 's/.*, dynamics \([0-9.]*\) s .*/\1/p' <<<"$line")
    share=-
    [ -z "$dyn" ] || share=$(calc '%.0f%%' "100 * $dyn / $t")
    farm="- - -"
    [ "$b" != bin ] || farm=$(scale_farm "$rate")
    read -r sent mk wk <<<"$farm"
    [ "$mk" = - ] || [ "$mk" = '?' ] || mk=$(calc '%.0f' "$mk / 1024")
    [ "$wk" = - ] || [ "$wk" = '?' ] || wk=$(calc '%.0f' "$wk / 1024")
    label=now
    [ "$b" = bin ] || label=before
    printf '  %-8s %9s %-7s %8s %8s %6s %9s %9s %11s\n' "$rate" "${n:-?}" "$label" "${t:-?}" \
      "$(calc '%.2f' "$cpu")" "$share" "$mk" "$wk" "$sent"
  done
done
echo
fi

[ -z "$only" ] || exit 0

# Process scaling: every render and worker here has one thread (--threads 1), so that 1 and 2
# workers compare like with like; the last row is one worker on all cores instead.
echo "== farm scaling: default scene frames $scale_frames (320x240, spp 8), fastest of $reps run(s), wall s"
best_r='' best_1='' best_2='' best_t=''
for _ in $(seq "$reps"); do
  t0=$(now)
  run bin/stf render --frames "$scale_frames" --out "$tmp/s_%04d.exr" --quiet --threads 1 2>"$tmp/render.err"
  t=$(calc '%.3f' "$(now) - $t0")
  best_r=$(calc '%.3f' "${best_r:-1e9} < $t ? ${best_r:-1e9} : $t")
  t=$(farm_time 1 "" "--threads 1" --frames "$scale_frames" --out "$tmp/f1_%04d.exr")
  best_1=$(calc '%.3f' "${best_1:-1e9} < $t ? ${best_1:-1e9} : $t")
  t=$(farm_time 2 "" "--threads 1" --frames "$scale_frames" --out "$tmp/f2_%04d.exr")
  best_2=$(calc '%.3f' "${best_2:-1e9} < $t ? ${best_2:-1e9} : $t")
  t=$(farm_time 1 "" "" --frames "$scale_frames" --out "$tmp/ft_%04d.exr")
  best_t=$(calc '%.3f' "${best_t:-1e9} < $t ? ${best_t:-1e9} : $t")
done
# The machine's own ceiling: the same short render alone, then two copies at once (equal work).
cf=1-12
t0=$(now)
run bin/stf render --frames "$cf" --out "$tmp/c1_%04d.exr" --quiet --threads 1 2>/dev/null
t_one=$(calc '%.3f' "$(now) - $t0")
t0=$(now)
timeout 600 bin/stf render --frames "$cf" --out "$tmp/c2_%04d.exr" --quiet --threads 1 2>/dev/null &
child=$!
run bin/stf render --frames "$cf" --out "$tmp/c3_%04d.exr" --quiet --threads 1 2>/dev/null
child=$(jobs -p | head -1)
[ -z "$child" ] || wait "$child"
child=
t_two=$(calc '%.3f' "$(now) - $t0")
printf '  %-44s %s\n' "bin/stf render --threads 1 (1 process)" "$best_r"
printf '  %-44s %s / %s\n' "stf render frames $cf alone / 2 copies at once" "$t_one" "$t_two"
printf '  %-44s %s\n' "farm, 1 worker x 1 thread (local-farm.sh)" "$best_1"
printf '  %-44s %s\n' "farm, 2 workers x 1 thread" "$best_2"
printf '  %-44s %s\n' "farm, 1 worker x $(nproc) threads" "$best_t"
printf '  %-44s %s   (target >= 1.8 on 2 cores)\n' "t(1 worker) / t(2 workers)" "$(calc '%.3f' "$best_1 / $best_2")"
printf '  %-44s %s   (target <= 1.05)\n' "t(farm, 1 worker) / t(stf render)" "$(calc '%.3f' "$best_1 / $best_r")"
printf '  %-44s %s   (what this machine allows)\n' "ceiling: 2 t(alone) / t(2 copies at once)" "$(calc '%.3f' "2 * $t_one / $t_two")"
printf '  %-44s %s\n' "t(2 workers x 1) / t(1 worker x $(nproc))" "$(calc '%.3f' "$best_2 / $best_t")"
for f in f2 ft; do
  same=identical
  oiiotool "$tmp/s_0001.exr" "$tmp/${f}_0001.exr" --diff >/dev/null 2>&1 || same=DIFFERENT
  printf '  %-44s %s\n' "frame 1 pixels: stf render vs farm $f (oiiotool)" "$same"
done
echo

echo "== bytes per frame, default scene frame 48, counted by the master (its log line for the frame)"
run bin/stf particles --frames 48 --out "$tmp/p_%04d.csv" 2>/dev/null
n=$(($(wc -l <"$tmp/p_0048.csv") - 1))
nsteps=$(tail -n +2 "$tmp/p_0048.csv" | cut -d, -f5 | sort -u | wc -l)
printf '  %-44s %s\n' "particles n, time steps" "$n, $nsteps"
printf '  %-44s %s\n' "4D particle set (x,y,z,t float32: 16 n)" "$((16 * n))"
# bytes_line WORKERS: a one-frame job on a fresh master; prints the master's line for frame 48.
bytes_line() {
  local ep="ipc://$tmp/b$1.sock" pids=() p line
  bin/stf-master --bind "$ep" --state :memory: --out-root "$tmp" >"$tmp/b$1.log" 2>&1 & pids+=("$!")
  for _ in $(seq "$1"); do bin/stf-worker --connect "$ep" >/dev/null 2>&1 & pids+=("$!"); done
  timeout 120 bin/stf submit --master "$ep" --frames 48 --out "$tmp/b$1_%04d.exr" --wait >/dev/null 2>&1 || true
  line=$(grep 'frame 48:' "$tmp/b$1.log" || true)
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
  sed -n 's/.* \([0-9]*\) bytes to workers and \([0-9]*\) from them.*/\1 \2/p' <<<"$line"
}
for nw in 1 2; do
  read -r sent got <<<"$(bytes_line "$nw")"
  printf '  %-44s %s\n' "sent to $nw worker(s) (JOB, FRAME, TILEs, heartbeats)" "${sent:-?}"
  printf '  %-44s %s\n' "received from $nw worker(s) (RESULTs, ...)" "${got:-?}"
done
echo

iw=64 ih=48 itile=1 iframes=1-8
itiles=$(( ((iw + itile - 1) / itile) * ((ih + itile - 1) / itile) * 8 ))
echo "== master intake: ${iw}x${ih}, --tile $itile, spp 1, gas.rate 0, frames $iframes ($itiles tiles), 2 workers"
for credit in 2 16; do
  t=$(farm_time 2 "--tile $itile" "--credit $credit" --frames "$iframes" --set image.width=$iw \
    --set image.height=$ih --set render.spp=1 --set gas.rate=0 --out "$tmp/i_%04d.exr")
  printf '  %-44s %s\n' "tile results per second, --credit $credit" "$(calc '%.0f' "$itiles / $t")  ($t s)"
done
