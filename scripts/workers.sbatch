#!/usr/bin/env bash
# scripts/workers.sbatch: a Slurm batch job of render-farm workers that connect back to a master
# running outside the allocation (on a login node or workstation the compute nodes can reach).
#
# usage: on the master's host:  bin/stf-master --bind tcp://0.0.0.0:5555
#        then, from the checkout: STF_MASTER=tcp://MASTERHOST:5555 sbatch scripts/workers.sbatch
#        more workers or time:    sbatch --ntasks=32 --time=04:00:00 scripts/workers.sbatch
#        submit jobs as usual:    bin/stf submit scene.ini --master tcp://MASTERHOST:5555
# Each Slurm task is one single-threaded bin/stf-worker (hence --cpus-per-task=1). The workers run
# until the allocation's time limit (Slurm sends SIGTERM, and a worker tells the master BYE, so its
# tiles are requeued at once) or `scancel JOBID`. The master requeues the tiles of a worker that
# vanishes without BYE after 3 missed heartbeats, so preemption or a node failure costs only time.
# Assumptions: the checkout is built at the submission directory on a file system the compute
# nodes share; STF_MASTER (exported by sbatch with the default --export=ALL) names the master as
# the compute nodes see it; its port is open to them. Worker logs: stf-workers-JOBID.out.
#SBATCH --job-name=stf-workers
#SBATCH --ntasks=4
#SBATCH --cpus-per-task=1
#SBATCH --time=01:00:00
#SBATCH --output=stf-workers-%j.out
#SBATCH --signal=TERM@30
set -euo pipefail

: "${STF_MASTER:?set STF_MASTER=tcp://MASTERHOST:PORT before sbatch (the master as the nodes see it)}"
cd "${SLURM_SUBMIT_DIR:-.}"
[ -x bin/stf-worker ] || { echo "workers.sbatch: $(pwd)/bin/stf-worker is not built" >&2; exit 1; }
case $STF_MASTER in
  *://127.*|*://localhost*|ipc://*) echo "workers.sbatch: warning: $STF_MASTER is local to each node" >&2 ;;
esac

echo "workers.sbatch: ${SLURM_NTASKS:-?} worker(s) on ${SLURM_JOB_NODELIST:-?} -> $STF_MASTER"
# --kill-on-bad-exit=0: one worker's failure does not end the others. The name shows in
# `stf workers` as node-taskid.
# shellcheck disable=SC2016  # expanded by the task's shell on its node
srun --kill-on-bad-exit=0 bash -c \
  'exec bin/stf-worker --connect "$STF_MASTER" --name "$(hostname -s)-$SLURM_PROCID" ${STF_WORKER_ARGS:-}'
