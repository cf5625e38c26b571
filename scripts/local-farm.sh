#!/usr/bin/env bash
# scripts/local-farm.sh: a whole render farm on this machine for one job: starts bin/stf-master on an
# ipc:// endpoint in a temporary folder and $WORKERS bin/stf-worker processes (default 2) that share
# this machine's cores, submits the scene, waits for the job, stops every process and exits with
# `stf submit --wait`'s exit code. The arguments are checked first (`stf submit --check`), so a
# bad one starts nothing; on a failure the logs are printed and the error comes last; the
# temporary folder is always removed. `scripts/local-farm.sh --help` lists the options and the
# environment (WORKERS, THREADS, MASTER_ARGS, WORKER_ARGS, FARM_TIMEOUT, KEEP_LOGS, STF_BIN).
set -euo pipefail

usage() {
  cat <<'EOF'
usage: scripts/local-farm.sh [SCENE.ini] [stf submit options]

Runs one job on a farm started here for it: a master on an ipc:// socket in a temporary
folder and WORKERS workers, then `stf submit ... --wait`; stops everything and exits with the
submit's exit code (0 done, 2 bad arguments, 3 job failed, 4 cancelled, 124 FARM_TIMEOUT, ...).
The arguments are checked with `stf submit --check` before anything starts.

arguments (passed to stf submit; see stf submit --help):
  SCENE.ini          the scene (default: the built-in one)
  --frames A-B       frame range
  --out PATTERN      output path with a printf frame number (default out/frame_%04d.exr);
                     a relative path resolves against the current directory; the farm's
                     master writes only under the deepest existing folder of its directory
  --set KEY=VALUE    override a scene key, repeatable
  --priority N, --json, --timeout S   as for stf submit
  --help             this text (nothing is started)
  (--master and --wait are this script's own: the farm is local and the job is waited for)

environment:
  WORKERS=N          worker processes (default 2: the smallest farm that sends each frame
                     to two workers and stitches tiles from both; 1 = one worker on every core)
  THREADS=N          render threads per worker (default: nproc divided among the workers, at
                     least 1), passed as --threads N
  MASTER_ARGS="..."  extra bin/stf-master options, e.g. "--tile 16"
  WORKER_ARGS="..."  extra bin/stf-worker options, e.g. "--credit 4"
  FARM_TIMEOUT=S     bound on the whole job in seconds (default 3600); then exit 124
  KEEP_LOGS=1        keep the temporary folder with the logs (its path is printed)
  STF_BIN=DIR        where stf, stf-master and stf-worker are (default: this checkout's bin/,
                     or PREFIX/bin for a copy installed by make install)
  TMPDIR=DIR         where the temporary folder is made (default /tmp)

On stderr it prints "local-farm: W worker(s) x T thread(s)" and "local-farm: job took S s"
(submit to end, measured here).
EOF
}

for a in "$@"; do
  case $a in
    --help|-h) usage; exit 0 ;;
    --master|--master=*|--wait)
      echo "local-farm: error: $a is not for this script: it runs its own master and waits (see --help)" >&2
      exit 2 ;;
  esac
done

# In a checkout this script sits in scripts/ beside bin/; installed (make install), in
# PREFIX/share/spacetime-farm/, two levels below PREFIX/bin/.
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/.." && pwd)
[ ! -x "$root/bin/stf" ] && [ -x "$here/../../bin/stf" ] && root=$(cd "$here/../.." && pwd)
bin=${STF_BIN:-$root/bin}
workers=${WORKERS:-2}
farm_timeout=${FARM_TIMEOUT:-3600}
for p in stf stf-master stf-worker; do
  [ -x "$bin/$p" ] || { echo "local-farm: $bin/$p is not built (run make)" >&2; exit 1; }
done
case $workers in ''|*[!0-9]*|0) echo "local-farm: error: WORKERS=$workers: expected a positive integer" >&2; exit 2;; esac
case $farm_timeout in ''|*[!0-9]*|0) echo "local-farm: error: FARM_TIMEOUT=$farm_timeout: expected a positive integer" >&2; exit 2;; esac
# The workers split the cores rather than each taking all of them: two workers of all cores
# each would oversubscribe the machine and time-slice their threads.
if [ -n "${THREADS:-}" ]; then
  threads=$THREADS
  case $threads in *[!0-9]*|0|00*) echo "local-farm: error: THREADS must be an integer in 1..1024 (THREADS=$threads)" >&2; exit 2;; esac
  [ "${#threads}" -le 4 ] && [ "$threads" -le 1024 ] ||
    { echo "local-farm: error: THREADS must be an integer in 1..1024 (THREADS=$threads)" >&2; exit 2; }
else
  threads=$(( $(nproc) / workers ))
  [ "$threads" -ge 1 ] || threads=1
fi
# stf submit's own checks, before anything starts: its message is the one line printed. No
# master is up yet: --check is pointed at none (and told not to wait for it), so that it checks
# here only and never asks some other master on the default endpoint; its note saying so is
# dropped.
rc=0
check_err=$("$bin/stf" submit "$@" --check --master "ipc:///nonexistent/stf-local-farm" \
  --timeout 0.1 2>&1 >/dev/null) || rc=$?
if [ "$rc" != 0 ]; then
  printf '%s\n' "$check_err" | grep -v '^stf: warning: no master answered' >&2 || true
  exit "$rc"
fi

tmp=
pids=()
failure=

# The master's --out-root for the submit's arguments: the part of --out's directory before any
# frame number, as stf submit resolves it (against the current directory), cut back to the
# deepest folder that exists (the master makes the rest) and resolved as the master resolves
# its root (symlinks followed). Arguments with values are stepped over as stf submit reads them.
output_root() {
  local out="out/frame_%04d.exr" d   # stf submit's default --out
  while [ $# -gt 0 ]; do
    case $1 in
      --out) out=${2:-}; shift ;;
      --set|--frames|--priority|--timeout) shift ;;
    esac
    shift
  done
  d=$(dirname -- "$out")
  while [[ $d == *%* ]]; do d=$(dirname -- "$d"); done
  [[ $d == /* ]] || d="$PWD/$d"
  while [ ! -d "$d" ]; do d=$(dirname -- "$d"); done
  (cd -- "$d" && pwd -P)
}

# shellcheck disable=SC2317  # called from the EXIT trap
print_logs() {
  for f in "$tmp"/*.log; do
    [ -f "$f" ] || continue
    echo "---- $(basename "$f") (last 40 lines)" >&2
    tail -n 40 "$f" >&2
  done
}

# Stops every process started here: SIGTERM (workers say BYE), then SIGKILL after 5 s.
# shellcheck disable=SC2317  # called from the EXIT trap
cleanup() {
  local rc=$?
  trap - EXIT INT TERM
  local p live
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for _ in $(seq 50); do
    live=0
    for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && live=1; done
    [ "$live" = 0 ] && break
    sleep 0.1
  done
  for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  [ -n "$tmp" ] || exit "$rc"
  if [ "$rc" = 0 ] && [ -s "$tmp/submit.err" ]; then cat "$tmp/submit.err" >&2; fi
  if [ "$rc" != 0 ]; then
    print_logs
    # The error comes last, where it is seen: the submit's own lines, then what failed here.
    if [ -s "$tmp/submit.err" ]; then
      echo "---- stf submit" >&2
      cat "$tmp/submit.err" >&2
    fi
    echo "local-farm: error: ${failure:-the job did not succeed} (exit $rc)" >&2
  fi
  if [ "${KEEP_LOGS:-0}" = 1 ]; then echo "local-farm: logs kept in $tmp" >&2; else rm -rf "$tmp"; fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM
tmp=$(mktemp -d "${TMPDIR:-/tmp}/stf-farm.XXXXXX")
ep="ipc://$tmp/master.sock"

# The master's state lives and dies with this one-job farm. Its socket sits in a folder only this
# user can open (mktemp -d), so no one else can submit; still, its output root is no wider than
# the job needs (MASTER_ARGS may set another --out-root, which wins).
out_root=$(output_root "$@")
# shellcheck disable=SC2086  # MASTER_ARGS / WORKER_ARGS are word lists on purpose
"$bin/stf-master" --bind "$ep" --state "$tmp/state.db" --out-root "$out_root" ${MASTER_ARGS:-} \
  >"$tmp/master.log" 2>&1 &
pids+=($!)

# The master is up once it answers; bounded to 10 s.
up=0
for _ in $(seq 40); do
  if "$bin/stf" workers --master "$ep" --timeout 0.25 >/dev/null 2>&1; then up=1; break; fi
  kill -0 "${pids[0]}" 2>/dev/null || break
  sleep 0.25
done
[ $up = 1 ] || { failure="the master did not come up on $ep (see master.log above)"; exit 1; }

for i in $(seq "$workers"); do
  # shellcheck disable=SC2086
  "$bin/stf-worker" --connect "$ep" --name "local-$i" --threads "$threads" ${WORKER_ARGS:-} \
    >"$tmp/worker-$i.log" 2>&1 &
  pids+=($!)
done

# All workers registered before the job starts, so timings compare like with like; bounded to 10 s.
joined=0
for _ in $(seq 40); do
  joined=$("$bin/stf" workers --master "$ep" --timeout 1 2>/dev/null | grep -c '^name=' || true)
  [ "$joined" -ge "$workers" ] && break
  sleep 0.25
done
[ "$joined" -ge "$workers" ] || { failure="only $joined of $workers workers joined (see the worker logs above)"; exit 1; }

echo "local-farm: $workers worker(s) x $threads thread(s)" >&2
t0=$(date +%s.%N)
# In the background, so that SIGINT/SIGTERM reach the traps at once rather than after the job.
timeout "$farm_timeout" "$bin/stf" submit "$@" --master "$ep" --wait 2>"$tmp/submit.err" &
pids+=($!)
rc=0
wait "${pids[-1]}" || rc=$?
if [ $rc = 124 ]; then failure="the job did not end within FARM_TIMEOUT=$farm_timeout s"; fi
if [ $rc != 0 ] && [ -z "$failure" ]; then
  failure=$(grep -m1 'error:' "$tmp/submit.err" | sed 's/^stf: error: //' || true)
fi
t1=$(date +%s.%N)
awk -v a="$t0" -v b="$t1" -v n="$workers" 'BEGIN { printf "local-farm: job took %.3f s with %d worker(s)\n", b - a, n }' >&2
exit $rc
