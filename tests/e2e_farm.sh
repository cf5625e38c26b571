#!/usr/bin/env bash
# tests/e2e_farm.sh: real stf-master, stf-worker and stf client processes on ipc:// endpoints in a
# temporary folder: farm frames are pixel-identical to `stf render` (with 2 workers, with a
# 3-thread worker against `stf render --threads 1`, after a worker's SIGKILL mid-frame, with a
# late worker), --threads checks, client exit codes, and the time from a worker's
# death to the requeue of its tiles (printed, not asserted). Every wait is bounded; every process
# started here is killed on exit, also when a check fails midway.
set -u
cd "$(dirname "$0")/.." || exit 1
top=$(pwd)
BIN=$top/bin
for p in stf stf-master stf-worker; do
  [ -x "$BIN/$p" ] || { echo "e2e_farm: $BIN/$p not built"; exit 1; }
done
command -v idiff >/dev/null || { echo "e2e_farm: idiff (openimageio-tools) not installed"; exit 1; }

. tests/lib_e2e.sh
trap 'echo "e2e_farm: interrupted"; exit 1' INT TERM HUP
# A watchdog, so that even a wait this file forgot to bound cannot hang it.
watchdog e2e_farm 180

t_start=$(date +%s.%N)
section() { echo "-- $1 ($(python3 -c "print('%.1f' % ($(date +%s.%N) - $t_start))") s)"; }
now() { date +%s.%N; }

HB=200
start_master() {  # start_master NAME [master options...]: endpoint in $ep, log in $tmp/NAME.log
  local name=$1; shift
  ep="ipc://$tmp/$name.sock"
  "$BIN/stf-master" --bind "$ep" --state :memory: --out-root "$tmp" --heartbeat-ms $HB --verbose "$@" >"$tmp/$name.log" 2>&1 &
  master_pid=$!
  pids+=("$master_pid")
  wait_for 5 stf status --timeout 0.5 || { echo "FAIL $name did not start"; cat "$tmp/$name.log"; exit 1; }
}
start_worker() {  # start_worker NAME [worker options...]: pid in $worker_pid
  local name=$1; shift
  "$BIN/stf-worker" --connect "$ep" --heartbeat-ms $HB --name "$name" "$@" >"$tmp/$name.log" 2>&1 &
  worker_pid=$!
  pids+=("$worker_pid")
}
stf() { timeout 20 "$BIN/stf" "$@" --master "$ep"; }
# worker_field NAME KEY: KEY's value in NAME's block of `stf workers` (empty if absent).
worker_field() {
  stf workers --timeout 2 | awk -v n="$1" -v k="$2=" \
    '$0 == "name=" n {f = 1} f && index($0, k) == 1 {print substr($0, length(k) + 1); exit}'
}
job_field() {  # job_field JOB KEY
  stf status "$1" --timeout 2 | awk -v k="$2=" 'index($0, k) == 1 {print substr($0, length(k) + 1)}'
}
gt0() { [ "${1:-0}" -gt 0 ] 2>/dev/null; }
worker_known() { [ -n "$(worker_field "$1" name)" ]; }
worker_lost() { [ "$(worker_field "$1" state)" = lost ]; }
render_ref() {  # render_ref PREFIX FRAMES SET...
  local out=$1 frames=$2; shift 2
  timeout 60 "$BIN/stf" render --frames "$frames" --out "${out}_%04d.exr" --quiet "$@" >/dev/null
}

# Small frames; float EXR so that the comparison sees every bit.
SMALL=(--set image.width=96 --set image.height=72 --set render.spp=2 --set image.exr_half=0)
# Slow enough (about 0.5 s a frame on one core) that tiles are in flight when a worker is killed.
SLOW=(--set image.width=96 --set image.height=72 --set render.spp=32 --set image.exr_half=0)

# --- a. two workers: pixel-identical to stf render; the comparison can fail ---------------------
section "a"
# One thread each and small tiles (90 in the job), so that neither worker's credit can hold the
# whole job while the other is slow to ask: "both workers rendered tiles" must not depend on
# how fast this machine is.
start_master ma --tile 16
start_worker a1 --threads 1
start_worker a2 --threads 1
wait_for 10 worker_known a1 && wait_for 10 worker_known a2
check "a: both workers joined" 0 $?
out=$(stf submit --frames 1-3 --out "$tmp/a_%04d.exr" "${SMALL[@]}" --wait --timeout 30)
check "a: submit --wait of a job that completes exits 0" 0 $?
check "a: submit --wait prints the job and its end" "job=1 state=done" "$(echo $out)"
render_ref "$tmp/ref" 1-3 "${SMALL[@]}"
check "a: stf render wrote the reference frames" 0 $?
same_frames "$tmp/a" "$tmp/ref" 1 3
check "a: 2-worker farm frames 1-3 are pixel-identical to stf render" 0 $?
render_ref "$tmp/seed2" 1 "${SMALL[@]}" --set render.seed=2
same_frames "$tmp/seed2" "$tmp/ref" 1 1
check "a: the comparison reports a frame with another render.seed as different" 1 $?
mkdir "$tmp/adir.exr"
stf submit --frames 1 --out "$tmp/adir.exr" "${SMALL[@]}" >/dev/null 2>"$tmp/submit.err"
check "a: a submit whose output the master cannot write exits 2" 2 $?
grep -q "adir.exr: cannot write: is a directory" "$tmp/submit.err"
check "a: and says why, before any job is made" 0 $?
check "a: both workers rendered tiles" "1 1" \
  "$(gt0 "$(worker_field a1 tiles_done)" && echo 1) $(gt0 "$(worker_field a2 tiles_done)" && echo 1)"

# --- d. exit codes: cancelled job 4, unknown job 6, cancelling a finished job 1 ----------------
section "d"
stf wait 1 --timeout 10 >/dev/null
check "d: wait on a done job exits 0" 0 $?
stf wait 999 --timeout 10 >/dev/null 2>&1
check "d: wait on an unknown job exits 6" 6 $?
stf status 999 >/dev/null 2>&1
check "d: status of an unknown job exits 6" 6 $?
stf cancel 999 >/dev/null 2>&1
check "d: cancel of an unknown job exits 6" 6 $?
stf cancel 1 >/dev/null 2>&1
check "d: cancel of a done job exits 1" 1 $?
# A job too big to finish before it is cancelled, however fast frames render; one waiter via
# submit --wait, one via wait.
timeout 30 "$BIN/stf" submit --master "$ep" --frames 1-100000 --out "$tmp/c_%06d.exr" "${SLOW[@]}" \
  --wait >"$tmp/sw.out" 2>&1 &
sw_pid=$!
pids+=("$sw_pid")
wait_for 10 grep -q '^job=2$' "$tmp/sw.out"
check "d: the big job got id 2" 0 $?
timeout 30 "$BIN/stf" wait 2 --master "$ep" >"$tmp/w.out" 2>&1 &
w_pid=$!
pids+=("$w_pid")
wait_for 10 grep -q 'job 2 frame 1:' "$tmp/ma.log"
check "d: cancel of a running job prints state=cancelled" "state=cancelled" "$(stf cancel 2)"
wait $w_pid
check "d: stf wait on a cancelled job exits 4" 4 $?
wait $sw_pid
check "d: submit --wait of a cancelled job exits 4" 4 $?
check "d: status says cancelled" cancelled "$(job_field 2 state)"
# The master moves on: the next job runs and completes.
stf submit --frames 2 --out "$tmp/d_%04d.exr" "${SMALL[@]}" --wait --timeout 30 >/dev/null
check "d: a job after the cancelled one completes" 0 $?
same_frames "$tmp/d" "$tmp/ref" 2 2
check "d: and its frame is pixel-identical" 0 $?
# A job whose first frame lies minutes of dynamics away: cancel and shutdown must not wait for them.
far=$(stf submit --frames 900000 --out "$tmp/far_%04d.exr" "${SMALL[@]}" | sed 's/^job=//')
wait_for 10 grep -q "job $far: dynamics running" "$tmp/ma.log"
check "d: the far-frame job started its dynamics" 0 $?
check "d: cancel during the dynamics prints state=cancelled" "state=cancelled" "$(stf cancel "$far")"
stf submit --frames 1 --out "$tmp/n_%04d.exr" "${SMALL[@]}" --wait --timeout 10 >/dev/null
check "d: the next job completes without waiting for the cancelled dynamics" 0 $?
# One frame interval of a million seconds (anim.fps = 1e-6, in range): the dynamics take it in
# pieces, each a stop point, so neither a cancel nor SIGTERM waits for the interval's end.
lowfps=(--set anim.fps=0.000001 --frames 2)
slow=$(stf submit "${lowfps[@]}" --out "$tmp/lf_%04d.exr" "${SMALL[@]}" | sed 's/^job=//')
wait_for 10 grep -q "job $slow: dynamics running" "$tmp/ma.log"
check "d: the low-fps job started its dynamics" 0 $?
check "d: cancel inside a long frame interval prints state=cancelled" "state=cancelled" "$(stf cancel "$slow")"
stf submit --frames 1 --out "$tmp/n2_%04d.exr" "${SMALL[@]}" --wait --timeout 10 >/dev/null
check "d: the next job completes without waiting for the rest of the interval" 0 $?
last=$(stf submit "${lowfps[@]}" --out "$tmp/lf_%04d.exr" "${SMALL[@]}" | sed 's/^job=//')
wait_for 10 grep -q "job $last: dynamics running" "$tmp/ma.log"
check "d: the second low-fps job started its dynamics" 0 $?
kill -TERM "$master_pid"
wait_for 5 exited "$master_pid"
check "d: SIGTERM inside a long frame interval stops the master within 5 s" 0 $?
wait_for 1 exited "$master_pid" && wait "$master_pid"
check "d: and it exits 0" 0 $?

# --- t. threads: a 3-thread worker says its cores and 3 threads, renders stf render --threads 1's bits
section "t"
start_master mt --tile 16
start_worker t1 --threads 3
wait_for 10 worker_known t1
check "t: the 3-thread worker joined" 0 $?
ncpu=$(nproc)   # the CPUs this shell, and so the worker, may run on (sched_getaffinity)
check "t: stf workers shows its $ncpu cores and 3 threads" "$ncpu 3" \
  "$(worker_field t1 cores) $(worker_field t1 threads)"
stf workers --json --timeout 2 | grep -q "\"name\":\"t1\",\"pid\":[0-9]*,\"cores\":$ncpu,\"threads\":3,"
check "t: stf workers --json shows its $ncpu cores and 3 threads" 0 $?
grep -q "worker t1 joined (pid [0-9]*, cores=$ncpu threads=3)" "$tmp/mt.log"
check "t: the master's log says cores=$ncpu threads=3" 0 $?
# Pinned to one CPU (the first this test may use: CPU 0 on an unpinned machine), a worker has 1
# core, and --threads defaults to it (taskset execs the worker, so $! is the worker's pid). It
# leaves before the job, which is the 3-thread worker's.
cpu1=$(taskset -pc $$ | sed 's/.*: *//; s/[-,].*//')
taskset -c "$cpu1" "$BIN/stf-worker" --connect "$ep" --heartbeat-ms $HB --name t0 >"$tmp/t0.log" 2>&1 &
t0_pid=$!
pids+=("$t0_pid")
wait_for 10 worker_known t0
check "t: a worker under taskset -c $cpu1 shows 1 core and 1 thread" "1 1" \
  "$(worker_field t0 cores) $(worker_field t0 threads)"
kill -TERM "$t0_pid"
wait_for 5 exited "$t0_pid"
t0_gone() { ! worker_known t0; }
wait_for 5 t0_gone
check "t: and it left (BYE)" 0 $?
stf submit --frames 1-2 --out "$tmp/t_%04d.exr" "${SMALL[@]}" --wait --timeout 30 >/dev/null
check "t: the job on the 3-thread worker completes" 0 $?
render_ref "$tmp/t1ref" 1-2 "${SMALL[@]}" --threads 1
same_frames "$tmp/t" "$tmp/t1ref" 1 2
check "t: 3-thread worker frames 1-2 are pixel-identical to stf render --threads 1" 0 $?
same_frames "$tmp/ref" "$tmp/t1ref" 1 2
check "t: stf render on all cores ($(nproc)) gives the bits of --threads 1" 0 $?
render_ref "$tmp/t5ref" 2 "${SMALL[@]}" --threads 5 --tile 7
same_frames "$tmp/t5ref" "$tmp/t1ref" 2 2
check "t: stf render --threads 5 --tile 7 gives the same bits" 0 $?
: >"$tmp/threads.err"
for bad in 0 1025 2.5; do
  "$BIN/stf-worker" --connect "$ep" --threads "$bad" >/dev/null 2>>"$tmp/threads.err"
  rc=$?
  check "t: stf-worker --threads '$bad' exits 2" 2 $rc
  timeout 10 "$BIN/stf" render --frames 1 --out "$tmp/never_%04d.exr" --threads "$bad" 2>>"$tmp/threads.err"
  check "t: stf render --threads '$bad' exits 2" 2 $?
done
check "t: each bad --threads got one line saying what is expected" 6 \
  "$(grep -c 'threads.*expected an integer in 1\.\.1024' "$tmp/threads.err")"
[ ! -e "$tmp/never_0001.exr" ]
check "t: and nothing was rendered" 0 $?
"$BIN/stf-worker" --help | grep -q -- '--threads N'
check "t: stf-worker --help lists --threads" 0 $?
"$BIN/stf" render --help | grep -q -- '--threads N'
check "t: stf render --help lists --threads" 0 $?
kill -TERM "$master_pid"
wait_for 5 exited "$master_pid"
# Credit is per thread: with --credit 2 a 4-thread worker is handed 8 tiles, a 1-thread one 2.
# Both are stopped once they have joined, so no tile comes back before it is counted; the slow
# heartbeat keeps the master from giving up on them meanwhile.
start_master mk --tile 16 --heartbeat-ms 3000
start_worker k4 --threads 4 --credit 2
k4_pid=$worker_pid
start_worker k1 --threads 1 --credit 2
k1_pid=$worker_pid
wait_for 10 worker_known k4 && wait_for 10 worker_known k1
check "t: a 4-thread and a 1-thread worker joined" 0 $?
wait_for 10 grep -q 'worker k4 ready' "$tmp/mk.log" && wait_for 10 grep -q 'worker k1 ready' "$tmp/mk.log"
check "t: and both are ready" 0 $?
kill -STOP "$k4_pid" "$k1_pid"
stf submit --frames 1 --out "$tmp/k_%04d.exr" "${SLOW[@]}" >/dev/null   # 30 tiles of 16 pixels
inflight_is() { [ "$(worker_field "$1" tiles_inflight)" = "$2" ]; }
wait_for 5 inflight_is k4 8
check "t: the 4-thread worker holds 2 x 4 tiles" 8 "$(worker_field k4 tiles_inflight)"
check "t: the 1-thread worker holds 2" 2 "$(worker_field k1 tiles_inflight)"
kill -9 "$k4_pid" "$k1_pid"
{ wait "$k4_pid" "$k1_pid"; } 2>/dev/null
kill -TERM "$master_pid"
wait_for 5 exited "$master_pid"

# --- b, e. SIGKILL one of two workers mid-frame: the job completes with identical pixels --------
section "b, e"
# Whether b2 holds tiles when it is killed must not depend on how fast frames render: both
# workers are stopped (once the master has their READY) before the job is submitted, so the
# tiles the master hands b2 stay in flight until b2 is killed, whatever the job's size. A 1 s
# heartbeat (3 s liveness) keeps the master from giving up on them while they are stopped.
HB_B=1000
start_master mb --tile 16 --heartbeat-ms $HB_B
start_worker b1
b1_pid=$worker_pid
start_worker b2
b2_pid=$worker_pid
wait_for 10 grep -q 'worker b1 ready' "$tmp/mb.log" && wait_for 10 grep -q 'worker b2 ready' "$tmp/mb.log"
check "b: both workers joined and are ready" 0 $?
kill -STOP "$b1_pid" "$b2_pid"
job=$(stf submit --frames 1-3 --out "$tmp/b_%04d.exr" "${SLOW[@]}" | sed 's/^job=//')
check "b: slow job submitted" 1 "$job"
b2_holds() { gt0 "$(worker_field b2 tiles_inflight)"; }
wait_for 10 b2_holds
b2_held=$(worker_field b2 tiles_inflight)
check "b: b2 holds tiles of the job (it cannot return them while stopped)" 1 "$(gt0 "$b2_held" && echo 1)"
t_kill=$(now)
kill -9 "$b2_pid"
{ wait "$b2_pid"; } 2>/dev/null  # reaped quietly
kill -CONT "$b1_pid"
# e. The master logs the requeue when it declares the worker dead (or a send to it fails).
if wait_for 10 grep -Eq 'b2.*presumed' "$tmp/mb.log"; then
  t_requeue=$(now)
  wait_for 10 worker_lost b2
  check "b: stf workers lists the killed worker as lost" 0 $?
  t_gone=$(now)
  silent=$(grep -Eo 'b2 silent for [0-9.]+ s' "$tmp/mb.log" | head -1)
  requeued=$(grep -A1 'b2.*presumed' "$tmp/mb.log" | grep -Eo '[0-9]+ tile\(s\) requeued' | head -1)
  echo "figure: SIGKILL -> tiles requeued (master log line seen): $(python3 -c "print('%.3f' % ($t_requeue - $t_kill))") s" \
       "(heartbeat $HB_B ms; master: ${requeued:-no count}, ${silent:-found by a failed send})"
  echo "figure: SIGKILL -> worker listed as lost by stf workers: $(python3 -c "print('%.3f' % ($t_gone - $t_kill))") s"
  check "b: the master requeued the $b2_held tiles b2 held when it was killed" "$b2_held tile(s) requeued" "$requeued"
else
  check "e: the master logged the requeue of b2's tiles" 0 1
fi
stf wait "$job" --timeout 40 >/dev/null
check "b: the job completes after the SIGKILL (wait exits 0)" 0 $?
# e. A stopped worker keeps its connection open, so only the heartbeat liveness can find it.
start_worker b3
b3_pid=$worker_pid
wait_for 10 worker_known b3
t_stop=$(now)
kill -STOP "$b3_pid"
if wait_for 10 grep -q 'b3 silent for' "$tmp/mb.log"; then
  echo "figure: SIGSTOP -> worker presumed dead by heartbeat liveness (log line seen):" \
       "$(python3 -c "print('%.3f' % ($(now) - $t_stop))") s (master: $(grep -Eo 'b3 silent for [0-9.]+ s' "$tmp/mb.log"))"
else
  check "e: the master declared the stopped worker b3 dead" 0 1
fi
worker_lost b3
check "e: stf workers lists the stopped worker as lost" 0 $?
kill -9 "$b3_pid"
{ wait "$b3_pid"; } 2>/dev/null
render_ref "$tmp/bref" 1-4 "${SLOW[@]}"
same_frames "$tmp/b" "$tmp/bref" 1 3
check "b: its frames are pixel-identical to stf render" 0 $?
gt0 "$(worker_field b1 tiles_done)"
check "b: the surviving worker rendered the rest" 0 $?

# --- c. a worker started after the job began takes work ----------------------------------------
section "c"
# c1 is stopped (once ready) before the job, so that the job is under way, its first tiles held
# by c1, when c2 joins, and c2 gets tiles of its own however fast frames render; the 1 s
# heartbeat keeps c1 from being given up on meanwhile.
start_master mc --tile 16 --heartbeat-ms 1000
start_worker c1
c1_pid=$worker_pid
wait_for 10 grep -q 'worker c1 ready' "$tmp/mc.log"
kill -STOP "$c1_pid"
job=$(stf submit --frames 1-4 --out "$tmp/cl_%04d.exr" "${SLOW[@]}" | sed 's/^job=//')
c1_holds() { gt0 "$(worker_field c1 tiles_inflight)"; }
wait_for 10 c1_holds
check "c: the job is under way with one worker (c1 holds its tiles)" 0 $?
start_worker c2
c2_holds() { gt0 "$(worker_field c2 tiles_inflight)"; }
wait_for 10 c2_holds
check "c: the late worker joined and was given tiles" 0 $?
kill -CONT "$c1_pid"
stf wait "$job" --timeout 40 >/dev/null
check "c: the job completes" 0 $?
gt0 "$(worker_field c2 tiles_done)"
check "c: the late worker rendered tiles (tiles_done > 0)" 0 $?
same_frames "$tmp/cl" "$tmp/bref" 1 4
check "c: frames are pixel-identical to stf render" 0 $?

section "end"
[ $fail = 0 ] && echo "e2e_farm: all passed" || {
  echo "e2e_farm: FAILED; logs:"; tail -n 30 "$tmp"/*.log; }
exit $fail
