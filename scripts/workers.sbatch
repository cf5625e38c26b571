#!/usr/bin/env bash
# scripts/workers.sbatch: a Slurm batch job of render-farm workers that connect back to a master
# running outside the allocation (on a login node or workstation the compute nodes can reach).
#
# usage: on the master's host:  bin/stf-master --bind tcp://0.0.0.0:5555
#        then, from the checkout: STF_MASTER=tcp://MASTERHOST:5555 sbatch scripts/workers.sbatch
#        or, naming it for sbatch: sbatch --export=ALL,STF_MASTER=tcp://MASTERHOST:5555 scripts/workers.sbatch
#        (--export=STF_MASTER=... alone would drop the rest of the environment: PATH and all)
#        more nodes, time:        sbatch --nodes=16 --time=04:00:00 scripts/workers.sbatch
#        share nodes instead:     sbatch --oversubscribe --cpus-per-task=8 --mem=16G scripts/workers.sbatch
#        less memory per node:    sbatch --mem=64G ... (or SBATCH_MEM_PER_NODE=64G sbatch ...)
#        submit jobs as usual:    bin/stf submit scene.ini --master tcp://MASTERHOST:5555
# One worker per node on all of the node's CPUs: --exclusive gives the job every CPU of each node,
# and srun, not given --cpus-per-task, gives its one task per node all the job's CPUs there. The
# worker gets --threads $SLURM_CPUS_ON_NODE, the CPUs of its step on its own node, so nodes of
# different sizes each get their own count (and a Slurm without CPU binding, task/none, cannot
# leave it at the whole machine's). A node keeps one copy of each frame and its particle map,
# and all its threads share it. With --cpus-per-task=N (and --oversubscribe, so that the job takes
# N CPUs of a node instead of the whole node) each worker gets N threads. The workers run until
# the allocation's time limit (Slurm sends SIGTERM, and a worker tells the master BYE, so its
# tiles are requeued at once) or `scancel JOBID`. The master requeues the tiles of a worker that
# vanishes without BYE after 3 missed heartbeats, so preemption or a node failure costs only time.
# A worker that has heard no master STF_GIVE_UP seconds (default 300) after it starts exits 1
# (stf-worker --give-up), so that a job whose master is unreachable (a wrong STF_MASTER, a
# firewall, a master not started yet) frees its nodes and ends FAILED, its log saying why,
# instead of idling to the time limit; once joined, a worker waits for a master that goes away
# as long as the job runs. STF_GIVE_UP=0 waits for ever.
# Memory: --mem=0 asks for all of each node's memory, which --exclusive alone does not (a Slurm
# that counts memory, CR_*_Memory, would give the job DefMemPerCPU x CPUs or DefMemPerNode, and
# its cgroup would kill a worker that holds a large particle map and the frames of several jobs
# past that). srun's step takes the job's memory on its node (SLURM_MEM_PER_NODE, which srun
# reads as --mem). To ask for less, give sbatch --mem=SIZE, or set SBATCH_MEM_PER_NODE=SIZE,
# Slurm's own variable for --mem, which overrides this script's #SBATCH line as a command-line
# option does. Sharing nodes (--oversubscribe) needs --mem=SIZE too, or one job takes a node's
# memory whole; it must be --mem, not --mem-per-cpu: sbatch refuses two kinds in one job.
# `stf workers` shows each worker's threads and its cores (the CPUs it may run on).
# Assumptions: the checkout is built at the submission directory on a file system the compute
# nodes share; STF_MASTER (exported by sbatch with the default --export=ALL) names the master as
# the compute nodes see it; its port is open to them. Worker logs: stf-workers-JOBID.out.
#SBATCH --job-name=stf-workers
#SBATCH --nodes=4
#SBATCH --ntasks-per-node=1
#SBATCH --exclusive
#SBATCH --mem=0
#SBATCH --time=01:00:00
#SBATCH --output=stf-workers-%j.out
#SBATCH --signal=TERM@30
set -euo pipefail

: "${STF_MASTER:?set STF_MASTER=tcp://MASTERHOST:PORT before sbatch (the master as the nodes see it)}"
cd "${SLURM_SUBMIT_DIR:-.}"
# The submission directory's checkout, else an installed stf-worker on the PATH (make install).
worker=bin/stf-worker
[ -x "$worker" ] || worker=$(command -v stf-worker) ||
  { echo "workers.sbatch: $(pwd)/bin/stf-worker is not built and no stf-worker is on the PATH" >&2; exit 1; }
export STF_WORKER_BIN=$worker
export STF_GIVE_UP=${STF_GIVE_UP:-300}
case $STF_GIVE_UP in
  ''|*[!0-9]*) echo "workers.sbatch: STF_GIVE_UP must be a number of seconds (0: wait for ever)" >&2; exit 2 ;;
esac
case $STF_MASTER in
  *://127.*|*://localhost*|ipc://*) echo "workers.sbatch: warning: $STF_MASTER is local to each node" >&2 ;;
esac

# --kill-on-bad-exit=0: one worker's failure does not end the others. --cpus-per-task, when
# sbatch was given it, is passed on because srun does not inherit it from sbatch since Slurm
# 22.05 (each task would get one CPU); without it srun's step has every CPU of the job on each
# node. The name shows in `stf workers` as node-jobid-taskid: unique when two batch jobs share a
# node.
if [ -n "${SLURM_CPUS_PER_TASK:-}" ]; then
  step=(--cpus-per-task="$SLURM_CPUS_PER_TASK")
  echo "workers.sbatch: ${SLURM_NTASKS:-?} worker(s) x $SLURM_CPUS_PER_TASK thread(s) on ${SLURM_JOB_NODELIST:-?} -> $STF_MASTER"
else
  step=()
  echo "workers.sbatch: ${SLURM_NTASKS:-?} worker(s), each on all of its node's CPUs (${SLURM_JOB_CPUS_PER_NODE:-?}), on ${SLURM_JOB_NODELIST:-?} -> $STF_MASTER"
fi
# The job's --mem, as Slurm sets it in SLURM_MEM_PER_NODE (MB), in the job's log.
case ${SLURM_MEM_PER_NODE:-} in
  '') echo "workers.sbatch: memory per node: not set by Slurm" ;;
  0) echo "workers.sbatch: memory per node: all of it" ;;
  *) echo "workers.sbatch: memory per node: $SLURM_MEM_PER_NODE MB" ;;
esac
# In the task: --cpus-per-task's N, else SLURM_CPUS_ON_NODE, its step's CPUs on its node (neither:
# the worker's default, the CPUs it may run on).
# shellcheck disable=SC2016  # expanded by the task's shell on its node
srun --kill-on-bad-exit=0 --ntasks-per-node=1 "${step[@]}" bash -c \
  'set -f   # STF_WORKER_ARGS is split into words, never globbed
   n=${SLURM_CPUS_PER_TASK:-${SLURM_CPUS_ON_NODE:-}}
   exec "$STF_WORKER_BIN" --connect "$STF_MASTER" --name "$(hostname -s)-$SLURM_JOB_ID-$SLURM_PROCID" \
     --give-up "$STF_GIVE_UP" ${n:+--threads "$n"} ${STF_WORKER_ARGS:-}'
