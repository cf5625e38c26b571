#!/usr/bin/env bash
# tests/e2e_slurm.sh: scripts/workers.sbatch under a real one-node Slurm started here: munged,
# slurmctld and slurmd from Debian's slurm-wlm and munge, on private ports, with a generated
# slurm.conf and every state, spool, socket and log file in the test's temporary folder. The
# workers of two batch jobs join a master on loopback, render a job whose frames must be
# pixel-identical to stf render, then the batch jobs are scancelled, every daemon started here is
# stopped, and nothing the batch jobs ran is left. Needs root (slurmd runs jobs as their user, munged as user munge): otherwise, or when
# Slurm cannot start, it prints SKIP with the reason and exits 77, which tests/run.sh counts.
set -u
cd "$(dirname "$0")/.." || exit 1
top=$(pwd)
BIN=$top/bin
for p in stf stf-master stf-worker; do
  [ -x "$BIN/$p" ] || { echo "e2e_slurm: $BIN/$p not built"; exit 1; }
done
skip() { echo "SKIP: e2e_slurm: $*"; exit 77; }
[ "$(id -u)" = 0 ] || skip "needs root (to run munged as user munge and slurmd)"
for c in munged slurmctld slurmd sbatch squeue scancel scontrol; do
  command -v $c >/dev/null || skip "$c is not installed (make deps installs slurm-wlm and munge)"
done
id munge >/dev/null 2>&1 || skip "there is no munge user (the munge package makes it)"
command -v idiff >/dev/null || { echo "e2e_slurm: idiff (openimageio-tools) not installed"; exit 1; }

. tests/lib_e2e.sh
watchdog e2e_slurm 180

# The daemons are stopped with SIGTERM first (slurmd then kills its job steps), then SIGKILL by
# lib_e2e.sh's cleanup; scancel runs before, while slurmctld can still take it.
daemons=()
slurm_jobs=()
stop_slurm() {
  local p
  [ ${#slurm_jobs[@]} = 0 ] || timeout 10 scancel "${slurm_jobs[@]}" >/dev/null 2>&1
  for p in "${daemons[@]}"; do kill -TERM "$p" 2>/dev/null; done
  for p in "${daemons[@]}"; do wait_for 10 exited "$p"; done
}
trap 'stop_slurm; e2e_cleanup' EXIT

free_port() { python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }

# --- munge: a fresh key, a private socket ------------------------------------------------------------
mdir=$tmp/munge
mkdir -p "$mdir"
chmod 0755 "$tmp"           # munged (user munge) must reach its folder inside
chown munge: "$mdir"
chmod 0700 "$mdir"
dd if=/dev/urandom of="$mdir/munge.key" bs=1024 count=1 status=none
chown munge: "$mdir/munge.key"
chmod 0400 "$mdir/munge.key"
msock=$mdir/munge.socket
# --force: /tmp above is world-writable (sticky), which munged otherwise refuses. setpriv execs
# munged itself (runuser would stay as its parent), so the pid stopped and checked is munged's.
setpriv --reuid=munge --regid=munge --init-groups -- munged --force --foreground --socket="$msock" --key-file="$mdir/munge.key" \
  --pid-file="$mdir/munged.pid" --log-file="$mdir/munged.log" --seed-file="$mdir/munged.seed" \
  >"$tmp/munged.out" 2>&1 &
munged_pid=$!
daemons+=("$!")
pids+=("$!")
wait_for 10 test -S "$msock" || skip "munged did not start: $(tail -n 3 "$tmp/munged.out" "$mdir/munged.log" 2>/dev/null | tr '\n' ' ')"
echo hi | munge --socket="$msock" 2>/dev/null | unmunge --socket="$msock" >/dev/null 2>&1 ||
  skip "munge cannot encode and decode a credential on $msock"
check "munged is the process this test stops" "$munged_pid" "$(cat "$mdir/munged.pid" 2>/dev/null)"

# --- slurm.conf ------------------------------------------------------------------------------------
sdir=$tmp/slurm
mkdir -p "$sdir/state" "$sdir/spool"
host=$(hostname -s)
ctld_port=$(free_port)
slurmd_port=$(free_port)
conf=$sdir/slurm.conf
cat >"$conf" <<EOF
ClusterName=stftest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$msock
StateSaveLocation=$sdir/state
SlurmdSpoolDir=$sdir/spool/%n
SlurmctldPidFile=$sdir/slurmctld.pid
SlurmdPidFile=$sdir/slurmd-%n.pid
SlurmctldLogFile=$sdir/slurmctld.log
SlurmdLogFile=$sdir/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SlurmctldTimeout=30
SlurmdTimeout=30
InactiveLimit=0
KillWait=5
SlurmdParameters=config_overrides
NodeName=stfnode NodeAddr=127.0.0.1 NodeHostname=$host CPUs=4 State=UNKNOWN
PartitionName=stf Nodes=stfnode Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$conf
slurmctld -D -i -f "$conf" >"$tmp/slurmctld.out" 2>&1 &
daemons+=("$!")
pids+=("$!")
slurmd -D -N stfnode -f "$conf" >"$tmp/slurmd.out" 2>&1 &
slurmd_pid=$!
daemons+=("$!")
pids+=("$!")
node_up() { scontrol show node stfnode 2>/dev/null | grep -Eq 'State=(IDLE|MIXED|ALLOCATED)'; }
wait_for 30 node_up || skip "Slurm did not bring the node up: $(tail -n 3 "$sdir/slurmctld.log" "$sdir/slurmd.log" 2>/dev/null | tr '\n' ' ')"
echo "ok   slurmctld and slurmd up on ports $ctld_port and $slurmd_port ($(scontrol show node stfnode | grep -o 'State=[A-Z+]*'))"

# --- a master on loopback, workers from workers.sbatch -------------------------------------------------
mport=$(free_port)
ep="tcp://127.0.0.1:$mport"
"$BIN/stf-master" --bind "$ep" --state "$tmp/state.db" --out-root "$tmp" --heartbeat-ms 500 >"$tmp/master.log" 2>&1 &
pids+=("$!")
stf() { timeout 60 "$BIN/stf" "$@" --master "$ep"; }
wait_for 5 stf status --timeout 0.5
check "master up on $ep" 0 $?
ncpu=$(nproc)   # a worker's cores: task/none binds nothing, so it may run on what this test may
# By default workers.sbatch takes whole nodes (--exclusive) and runs one worker per node on all
# of the node's CPUs: 4 here, as the node says it has (config_overrides), whatever the machine has.
count_workers() { stf workers --timeout 2 | grep -c '^state=\(idle\|busy\)'; }
# name=... comes before cores=... and threads=... in each block of stf workers.
worker_cpus() { stf workers | awk -F= '$1 == "name" {n = $2} $1 == "cores" {c = $2} $1 == "threads" {print n, c, $2}' | sort | tr '\n' ' '; }
job=$(STF_MASTER=$ep sbatch --parsable --nodes=1 --time=00:10:00 --output="$tmp/slurm-%j.out" \
      --chdir="$top" scripts/workers.sbatch 2>>"$tmp/sbatch.err")
check "sbatch scripts/workers.sbatch (its defaults) was accepted" 0 "$([ -n "$job" ]; echo $?)"
[ -n "$job" ] && slurm_jobs+=("$job")
one_joined() { [ "$(count_workers)" = 1 ]; }
wait_for 60 one_joined
check "its worker joined the master" 0 $?
check "the job has the whole node: 4 CPUs" "4" "$(scontrol show job "$job" | sed -n 's/.*NumCPUs=\([0-9]*\).*/\1/p')"
check "its one worker renders on all 4 of the node's CPUs (cores: the $ncpu it may run on)" \
  "$host-$job-0 $ncpu 4 " "$(worker_cpus)"
scancel "$job"
none_joined() { [ "$(count_workers)" = 0 ]; }
wait_for 30 none_joined
check "scancel: its worker left" 0 $?
slurm_jobs=()
# With --cpus-per-task=N (and --oversubscribe, which undoes the script's --exclusive) a job takes
# N CPUs of a node and its worker N threads, so that two batch jobs fit on the node side by side,
# one of 3 CPUs and one of 1: two workers, as a farm that grows by a second sbatch has.
declare -A want_threads
for cpus in 3 1; do
  job=$(STF_MASTER=$ep sbatch --parsable --nodes=1 --oversubscribe --cpus-per-task=$cpus --time=00:10:00 \
        --output="$tmp/slurm-%j.out" --chdir="$top" scripts/workers.sbatch 2>>"$tmp/sbatch.err")
  check "sbatch --oversubscribe --cpus-per-task=$cpus scripts/workers.sbatch was accepted" 0 "$([ -n "$job" ]; echo $?)"
  [ -n "$job" ] && slurm_jobs+=("$job") && want_threads[$host-$job-0]=$cpus
done
ntasks=${#slurm_jobs[@]}
joined() { [ "$(count_workers)" = "$ntasks" ]; }
wait_for 60 joined
check "the batch jobs' $ntasks workers joined the master" 0 $?
check "squeue shows the batch jobs running" "R R" "$(echo $(squeue -h -j "$(IFS=,; echo "${slurm_jobs[*]}")" -o %t 2>/dev/null))"
check "each is named HOST-JOBID-TASK, as workers.sbatch names them, with a thread per CPU of its job" \
  "$(for n in "${!want_threads[@]}"; do echo "$n $ncpu ${want_threads[$n]}"; done | sort | tr '\n' ' ')" \
  "$(worker_cpus)"
# What the batch jobs run, to check at the end that none of it is left: the workers (found by
# their endpoint), the batch scripts (slurmd's copies in our spool folder) and the slurmstepd
# parents of both (they detach from slurmd, so only their children lead to them).
workers=$(pgrep -f -- "stf-worker --connect $ep" | tr '\n' ' ')
scripts=$(pgrep -f -- "$sdir/spool/" | tr '\n' ' ')
steps=$(for p in $workers $scripts; do ps -o ppid= -p "$p"; done | tr -d ' ' | sort -u | tr '\n' ' ')
check "the batch jobs run $ntasks workers and $ntasks scripts, each under a slurmstepd" \
  "$ntasks $ntasks slurmstepd" "$(echo $workers | wc -w) $(echo $scripts | wc -w) $(for p in $steps; do ps -o comm= -p "$p"; done | sort -u | tr '\n' ' ' | sed 's/ $//')"

SMALL=(--set image.width=96 --set image.height=72 --set render.spp=4 --set image.exr_half=0)
out=$(stf submit --frames 10-13 --out "$tmp/farm_%04d.exr" "${SMALL[@]}" --wait --timeout 30)
check "a job rendered on the Slurm workers completes" "job=1 state=done" "$(echo $out)"
timeout 60 "$BIN/stf" render --frames 10-13 --out "$tmp/ref_%04d.exr" --quiet "${SMALL[@]}"
same_frames "$tmp/farm" "$tmp/ref" 10 13
check "its frames are pixel-identical to stf render" 0 $?
busy=$(stf workers | awk -F= '$1 == "tiles_done" && $2 > 0' | wc -l)
check "every Slurm worker rendered tiles" "$ntasks" "$busy"

# --- scancel: the workers leave, the master notices --------------------------------------------------
scancel "${slurm_jobs[@]}"
check "scancel accepted" 0 $?
gone() { ! squeue -h -j "$(IFS=,; echo "${slurm_jobs[*]}")" 2>/dev/null | grep -q .; }
wait_for 30 gone
check "the batch jobs are gone from squeue" 0 $?
slurm_jobs=()
wait_for 20 none_joined
check "their workers left the master (BYE on SIGTERM)" 0 $?
stop_slurm
daemons_left=0
for p in "${daemons[@]}"; do exited "$p" || daemons_left=$((daemons_left + 1)); done
check "munged, slurmctld and slurmd stopped" 0 "$daemons_left"
left_over=0
for p in $steps $scripts $workers; do exited "$p" || left_over=$((left_over + 1)); done
check "no slurmstepd, script or worker of the batch jobs is left" 0 "$left_over"
daemons=()

[ $fail = 0 ] && echo "e2e_slurm: all passed" || {
  echo "e2e_slurm: FAILED; logs:"; tail -n 15 "$tmp"/*.log "$tmp"/slurm-*.out "$sdir"/*.log 2>/dev/null; }
exit $fail
