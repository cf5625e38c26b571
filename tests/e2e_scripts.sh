#!/usr/bin/env bash
# tests/e2e_scripts.sh: the farm scripts end to end: scripts/local-farm.sh renders a small job,
# splits the cores among its workers and passes on a scene error's exit code;
# scripts/workers-ssh.sh start/stop against a fake `ssh` that runs the command here, with the
# host's cores split among its workers, counts with leading zeros refused, and a stale pid file
# (another program's pid) neither taken for a worker nor signalled; scripts/workers.sbatch
# parses and, under a fake `srun`, gives each node's worker all the node's CPUs (--threads
# $SLURM_CPUS_ON_NODE) or --cpus-per-task's, and --give-up $STF_GIVE_UP (default 300).
# Every wait is bounded; all processes die.
set -u
cd "$(dirname "$0")/.." || exit 1
for p in bin/stf bin/stf-master bin/stf-worker; do
  [ -x "$p" ] || { echo "e2e_scripts: $p not built"; exit 1; }
done

. tests/lib_e2e.sh
master_pid=
# shellcheck disable=SC2317  # called from the EXIT trap
cleanup() {
  if [ -n "$master_pid" ]; then kill -TERM "$master_pid" 2>/dev/null; fi
  # Workers the ssh test may have left behind, found by their pid files only.
  for f in "$tmp"/run/*.pid; do [ -f "$f" ] && kill -KILL "$(cat "$f")" 2>/dev/null; done
  wait 2>/dev/null
  e2e_cleanup
}
trap cleanup EXIT

# local-farm.sh: a 2-frame 64x48 job with 2 workers writes both frames and exits 0.
TMPDIR=$tmp WORKERS=2 FARM_TIMEOUT=60 timeout 90 scripts/local-farm.sh --frames 1-2 --set image.width=64 \
  --set image.height=48 --out "$tmp/farm_%04d.exr" >"$tmp/lf.out" 2>&1
check "local-farm: exit 0" 0 $?
check "local-farm: frames written" 2 "$(find "$tmp" -maxdepth 1 -name 'farm_*.exr' | wc -l)"
grep -q '^state=done' "$tmp/lf.out"
check "local-farm: job done" 0 $?
half=$(( $(nproc) / 2 )); [ "$half" -ge 1 ] || half=1
grep -q "^local-farm: 2 worker(s) x $half thread(s)$" "$tmp/lf.out"
check "local-farm: 2 workers split the $(nproc) cores" 0 $?
# Its master may write only where --out points: the deepest existing folder of --out's
# directory before a frame number (the master makes the rest), resolved; not /.
mkdir -p "$tmp/lfr/real" "$tmp/lfr/cwd"
ln -s "$tmp/lfr/real" "$tmp/lfr/link"
(cd "$tmp/lfr/cwd" && TMPDIR=$tmp KEEP_LOGS=1 FARM_TIMEOUT=60 timeout 90 "$OLDPWD/scripts/local-farm.sh" \
  --frames 1-2 --set image.width=16 --set image.height=12 --out ../link/new/s_%d/f.png) >"$tmp/lfr.out" 2>&1
check "local-farm: an output in a folder still to make, below a symlink: exit 0" 0 $?
check "local-farm: both frames are there" 2 "$(find "$tmp/lfr/real/new" -name f.png | wc -l)"
lfr_logs=$(sed -n 's/^local-farm: logs kept in //p' "$tmp/lfr.out")
grep -q "frames are written only under $(cd "$tmp/lfr/real" && pwd -P)\$" "$lfr_logs/master.log"
check "local-farm: the master's output root is the resolved folder --out needs" 0 $?
rm -rf "$lfr_logs"
TMPDIR=$tmp FARM_TIMEOUT=60 timeout 90 scripts/local-farm.sh --frames 1 --set image.width=16 \
  --set image.height=12 --out "$tmp/lfr/real/g.png" >"$tmp/lfr2.out" 2>&1
check "local-farm: an absolute --out with no frame number: exit 0" 0 $?
[ -f "$tmp/lfr/real/g.png" ]
check "local-farm: and the frame is there" 0 $?
TMPDIR=$tmp THREADS=0 timeout 60 scripts/local-farm.sh >"$tmp/lf3.out" 2>&1
check "local-farm: THREADS=0 exits 2" 2 $?
grep -q 'THREADS must be an integer in 1..1024' "$tmp/lf3.out"
check "local-farm: and says what THREADS takes" 0 $?
TMPDIR=$tmp timeout 60 scripts/local-farm.sh --set no_such.key=1 >"$tmp/lf2.out" 2>&1
check "local-farm: scene error passes exit 2 on" 2 $?

# local-farm.sh's own --help, and arguments checked before anything starts: the error is the
# last line, no "job took", and no temporary folder is left, whatever the outcome.
mkdir -p "$tmp/lft"
farm_dirs() { find "$tmp/lft" -maxdepth 1 -name 'stf-farm.*' | wc -l; }
TMPDIR=$tmp/lft timeout 30 scripts/local-farm.sh --help >"$tmp/lfh.out" 2>"$tmp/lfh.err"
check "local-farm --help: exit 0" 0 $?
for w in WORKERS MASTER_ARGS WORKER_ARGS FARM_TIMEOUT KEEP_LOGS --frames --out --set; do
  grep -q -- "$w" "$tmp/lfh.out"
  check "local-farm --help: names $w" 0 $?
done
check "local-farm --help: starts nothing" "" "$(cat "$tmp/lfh.err")"
check "local-farm --help: no temporary folder" 0 "$(farm_dirs)"
bad_case() {  # bad_case NAME WANTED_LAST_LINE_PART ARGS...
  local name=$1 want=$2
  shift 2
  TMPDIR=$tmp/lft timeout 60 scripts/local-farm.sh "$@" >"$tmp/lfb.out" 2>"$tmp/lfb.err"
  check "local-farm $name: exit 2" 2 $?
  tail -n 1 "$tmp/lfb.err" | grep -q -- "$want"
  check "local-farm $name: the error is the last line" 0 $?
  check "local-farm $name: nothing started" 0 "$(grep -c -e 'job took' -e stf-master -e stf-worker "$tmp/lfb.err")"
  check "local-farm $name: no temporary folder" 0 "$(farm_dirs)"
}
bad_case "--bogus" "unknown option '--bogus'" --bogus
bad_case "--frames 3-1" "--frames 3-1: expected N, A-B, A-BxS" --frames 3-1
bad_case "--out x.jpg" "the extension must be .exr or .png" --out x.jpg
bad_case "--master" "it runs its own master" --master tcp://127.0.0.1:5555
bad_case "--out /proc/x_%d.png" "/proc/x_1.png: cannot write" --frames 1 --out /proc/x_%d.png
WORKERS=0 bad_case "WORKERS=0" "WORKERS=0: expected a positive integer"
# A failure once the farm runs: the master refuses an output outside its --out-root, which
# stf submit --check cannot know; logs first, the error last.
mkdir -p "$tmp/root"
TMPDIR=$tmp/lft FARM_TIMEOUT=60 MASTER_ARGS="--out-root $tmp/root" timeout 90 scripts/local-farm.sh \
  --frames 1 --out "$tmp/outside_%d.png" >"$tmp/lfp.out" 2>"$tmp/lfp.err"
check "local-farm, output outside the master's root: exit 2" 2 $?
tail -n 1 "$tmp/lfp.err" | grep -q "^local-farm: error: master refused the job: $tmp/outside_1.png: outside the output root"
check "local-farm, output outside the master's root: the error is the last line" 0 $?
check "local-farm, output outside the master's root: no temporary folder" 0 "$(farm_dirs)"
KEEP_LOGS=1 TMPDIR=$tmp/lft FARM_TIMEOUT=60 MASTER_ARGS="--out-root $tmp/root" timeout 90 \
  scripts/local-farm.sh --frames 1 --out "$tmp/outside_%d.png" >/dev/null 2>&1
check "local-farm, KEEP_LOGS=1: the folder is kept" 1 "$(farm_dirs)"

# workers-ssh.sh with a fake ssh: skips options, takes the host, runs the command with sh here.
mkdir -p "$tmp/shim"
cat >"$tmp/shim/ssh" <<'EOF'
#!/bin/sh
while [ $# -gt 0 ]; do
  case $1 in -o) shift 2 ;; -*) shift ;; *) break ;; esac
done
shift
exec sh -c "$1"
EOF
chmod +x "$tmp/shim/ssh"
ep="ipc://$tmp/m.sock"
bin/stf-master --bind "$ep" --state :memory: --out-root "$tmp" --heartbeat-ms 200 >"$tmp/master.log" 2>&1 &
master_pid=$!
count_workers() { bin/stf workers --master "$ep" --timeout 2 2>/dev/null | grep -c '^name='; }
wait_workers() {  # wait_workers N: up to 10 s for the master to list N workers
  for _ in $(seq 40); do [ "$(count_workers)" = "$1" ] && return 0; sleep 0.25; done
  return 1
}
# The workers get the master's heartbeat interval, as they must.
PATH="$tmp/shim:$PATH" HOSTS="hosta hostb" N=2 MASTER=$ep STF_RUN=$tmp/run WORKER_ARGS="--heartbeat-ms 200" \
  timeout 30 scripts/workers-ssh.sh start >"$tmp/ssh.out" 2>&1
check "workers-ssh start: exit 0" 0 $?
check "workers-ssh start: 4 pid files" 4 "$(find "$tmp/run" -name '*.pid' 2>/dev/null | wc -l)"
wait_workers 4
check "workers-ssh start: master lists 4 workers" 0 $?
bin/stf workers --master "$ep" --timeout 2 2>/dev/null | grep -q '^name=hostb-2$'
check "workers-ssh start: workers named HOST-i" 0 $?
check "workers-ssh start: N=2 workers split the host's cores" "$half $half $half $half" \
  "$(echo $(bin/stf workers --master "$ep" --timeout 2 2>/dev/null | sed -n 's/^threads=//p'))"
PATH="$tmp/shim:$PATH" HOSTS="hosta" STF_RUN=$tmp/run timeout 30 scripts/workers-ssh.sh stop >>"$tmp/ssh.out" 2>&1
check "workers-ssh stop hosta: exit 0" 0 $?
wait_workers 2
check "workers-ssh stop hosta: hostb's 2 workers remain" 0 $?
PATH="$tmp/shim:$PATH" HOSTS="hostb" STF_RUN=$tmp/run timeout 30 scripts/workers-ssh.sh stop >>"$tmp/ssh.out" 2>&1
wait_workers 0
check "workers-ssh stop hostb: no workers left" 0 $?
check "workers-ssh stop: pid files removed" 0 "$(find "$tmp/run" -name '*.pid' | wc -l)"
HOSTS=hosta timeout 10 scripts/workers-ssh.sh start >/dev/null 2>&1
check "workers-ssh start without MASTER: exit 2" 2 $?
PATH="$tmp/shim:$PATH" HOSTS="hostc" THREADS=3 MASTER=$ep STF_RUN=$tmp/run WORKER_ARGS="--heartbeat-ms 200" \
  timeout 30 scripts/workers-ssh.sh start >>"$tmp/ssh.out" 2>&1
wait_workers 1
check "workers-ssh THREADS=3: one worker" 0 $?
check "workers-ssh THREADS=3: it has 3 threads, and the $(nproc) cores it may run on" "$(nproc) 3" \
  "$(echo $(bin/stf workers --master "$ep" --timeout 2 2>/dev/null | sed -n 's/^\(cores\|threads\)=//p'))"
PATH="$tmp/shim:$PATH" HOSTS="hostc" STF_RUN=$tmp/run timeout 30 scripts/workers-ssh.sh stop >>"$tmp/ssh.out" 2>&1
wait_workers 0
check "workers-ssh stop hostc: no workers left" 0 $?
HOSTS=hosta THREADS=x MASTER=$ep timeout 10 scripts/workers-ssh.sh start >/dev/null 2>&1
check "workers-ssh THREADS=x: exit 2" 2 $?
# Leading zeros: the remote sh's arithmetic would read 08 as a bad octal number, 00 as zero.
PATH="$tmp/shim:$PATH" HOSTS=hosta N=08 MASTER=$ep timeout 10 scripts/workers-ssh.sh start >"$tmp/n08.out" 2>&1
check "workers-ssh N=08: exit 2, saying what N takes" "2 workers-ssh: N must be an integer in 1..1024" \
  "$? $(cat "$tmp/n08.out")"
# A stale pid file (a reboot or a crash left it, and its pid is now another program's): start
# starts a worker all the same, and stop leaves that program alone.
sleep 60 &
other=$!
pids+=("$other")
echo "$other" >"$tmp/run/worker-hostd-1.pid"
PATH="$tmp/shim:$PATH" HOSTS="hostd" THREADS=1 MASTER=$ep STF_RUN=$tmp/run WORKER_ARGS="--heartbeat-ms 200" \
  timeout 30 scripts/workers-ssh.sh start >"$tmp/stale.out" 2>&1
check "workers-ssh start over a stale pid file: a worker starts" "0 1" "$? $(grep -c '^hostd: worker 1 started' "$tmp/stale.out")"
wait_workers 1
check "workers-ssh start over a stale pid file: the master lists it" 0 $?
echo "$other" >"$tmp/run/worker-hostd-2.pid"
PATH="$tmp/shim:$PATH" HOSTS="hostd" STF_RUN=$tmp/run timeout 30 scripts/workers-ssh.sh stop >"$tmp/stale2.out" 2>&1
wait_workers 0
check "workers-ssh stop: its worker is stopped" 0 $?
check "workers-ssh stop: the program of the stale pid file is left running, and said so" "0 1" \
  "$(kill -0 "$other" 2>/dev/null; echo $?) $(grep -c "pid $other is not an stf-worker any more, left alone" "$tmp/stale2.out")"
check "workers-ssh stop: both pid files removed" 0 "$(find "$tmp/run" -name 'worker-hostd-*.pid' | wc -l)"

bash -n scripts/workers.sbatch
check "workers.sbatch: parses" 0 $?
# Under a fake srun that, like Slurm since 22.05, gives the task only the --cpus-per-task it was
# passed, and otherwise every CPU of the job on the node (SLURM_CPUS_ON_NODE, FAKE_NODE_CPUS
# here), and a fake worker that records its command line.
mkdir -p "$tmp/slurm/bin"
cat >"$tmp/shim/srun" <<'EOF'
#!/bin/sh
echo "$@" >"$SRUN_LOG"
cpt=
while [ $# -gt 0 ]; do
  case $1 in --cpus-per-task=*) cpt=${1#*=}; shift ;; -*) shift ;; *) break ;; esac
done
if [ -n "$cpt" ]; then
  SLURM_PROCID=0 SLURM_CPUS_PER_TASK=$cpt SLURM_CPUS_ON_NODE=$cpt exec "$@"
fi
unset SLURM_CPUS_PER_TASK
SLURM_PROCID=0 SLURM_CPUS_ON_NODE=$FAKE_NODE_CPUS exec "$@"
EOF
printf '#!/bin/sh\necho "$@" >"$WORKER_LOG"\n' >"$tmp/slurm/bin/stf-worker"
chmod +x "$tmp/shim/srun" "$tmp/slurm/bin/stf-worker"
fake_sbatch() {  # fake_sbatch [VAR=VALUE...]: the batch script as Slurm would run it on a 12-CPU node
  env PATH="$tmp/shim:$PATH" SLURM_SUBMIT_DIR=$tmp/slurm SLURM_NTASKS=2 FAKE_NODE_CPUS=12 \
    STF_MASTER=tcp://farm-master:5555 SRUN_LOG=$tmp/srun.args WORKER_LOG=$tmp/worker.args "$@" \
    timeout 10 bash scripts/workers.sbatch >"$tmp/sbatch.out" 2>&1
}
fake_sbatch
check "workers.sbatch: runs under a fake srun" 0 $?
grep -q -- '--ntasks-per-node=1 bash ' "$tmp/srun.args"
check "workers.sbatch: srun gets one task per node and no --cpus-per-task (all the job's CPUs)" 0 $?
grep -q -- '--connect tcp://farm-master:5555 .*--threads 12' "$tmp/worker.args"
check "workers.sbatch: by default the worker gets --threads \$SLURM_CPUS_ON_NODE, all 12" 0 $?
grep -q -- ' --give-up 300 ' "$tmp/worker.args"
check "workers.sbatch: by default a worker gives up after 300 s without a master" 0 $?
fake_sbatch STF_GIVE_UP=0 STF_WORKER_ARGS='--verbose /*'
grep -q -- ' --give-up 0 .* --verbose /\*$' "$tmp/worker.args"
check "workers.sbatch STF_GIVE_UP=0: --give-up 0; STF_WORKER_ARGS split, not globbed" 0 $?
fake_sbatch STF_GIVE_UP=5m
check "workers.sbatch STF_GIVE_UP=5m: exit 2, before srun" "2 workers.sbatch: STF_GIVE_UP must be a number of seconds (0: wait for ever)" \
  "$? $(cat "$tmp/sbatch.out")"
fake_sbatch SLURM_CPUS_PER_TASK=6
check "workers.sbatch --cpus-per-task=6: runs under a fake srun" 0 $?
grep -q -- '--ntasks-per-node=1 --cpus-per-task=6 ' "$tmp/srun.args"
check "workers.sbatch --cpus-per-task=6: srun gets it too" 0 $?
grep -q -- '--connect tcp://farm-master:5555 .*--threads 6' "$tmp/worker.args"
check "workers.sbatch --cpus-per-task=6: the worker gets --threads 6" 0 $?
check "workers.sbatch: asks for one task per node, whole nodes with all their memory, and no --cpus-per-task" \
  "#SBATCH --ntasks-per-node=1 #SBATCH --exclusive #SBATCH --mem=0" \
  "$(echo $(grep -E '^#SBATCH --(ntasks-per-node|exclusive|cpus-per-task|mem)' scripts/workers.sbatch))"
fake_sbatch SLURM_MEM_PER_NODE=64000
check "workers.sbatch --mem=64000: its log says the memory per node" 1 \
  "$(grep -c '^workers.sbatch: memory per node: 64000 MB$' "$tmp/sbatch.out")"
grep -q -- '--mem' "$tmp/srun.args"
check "workers.sbatch: srun is given no --mem (its step takes the job's, from SLURM_MEM_PER_NODE)" 1 $?

[ $fail = 0 ] || { echo "---- master.log"; tail -n 30 "$tmp/master.log"; echo "---- ssh.out"; cat "$tmp/ssh.out"; }
exit $fail
