#!/usr/bin/env bash
# scripts/workers-ssh.sh: starts or stops render-farm workers on other machines over ssh.
#
# usage: HOSTS="host1 host2" N=2 MASTER=tcp://MASTERHOST:5555 scripts/workers-ssh.sh start
#        HOSTS="host1 host2" scripts/workers-ssh.sh stop
#   start: on each host, N background `bin/stf-worker --connect $MASTER` processes (nohup), named
#          HOST-i, with pid files and logs $STF_RUN/worker-HOST-i.{pid,log} on that host
#          (STF_RUN default /tmp/stf-workers-$USER); a worker whose pid file names a running
#          stf-worker is kept (a pid file whose process is gone or is another program, as after
#          a reboot, is stale: a new worker starts).
#          By default one worker per host renders on all of that host's cores: one copy of each
#          frame and its particle map per host, and a tile on every thread.
#   stop:  SIGTERM to each worker of that host's pid files (workers tell the master BYE; SIGKILL
#          after 10 s), then the pid files are removed; a pid that is not an stf-worker's any
#          more is left alone.
# environment: HOSTS (required), N (workers per host, 1..1024, default 1), MASTER (required for start),
#   THREADS (render threads per worker, default: the CPUs the remote shell may use, its nproc,
#   divided by N, at least 1),
#   STF_ROOT (the checkout, or the make install PREFIX, on the remote hosts; default: this one's path), STF_RUN,
#   WORKER_ARGS (extra stf-worker options), SSH (ssh command, default "ssh -o BatchMode=yes ...").
# Assumptions: passwordless ssh (keys or an agent) to every host; the project is built at the
#   same path (or STF_ROOT) on every host, e.g. on a shared file system; the master binds an
#   address the hosts can reach (stf-master --bind tcp://0.0.0.0:5555, or its host's address) and
#   MASTER names it as the hosts see it (not 127.0.0.1); a POSIX sh on every host (the commands
#   go to `sh -s` on its stdin, so any login shell, csh too, will do). Traffic is plain unless the master runs
#   CURVE: then pass WORKER_ARGS="--curve-key FILE --curve-server MASTER.pub" (see README).
# Exit status: 0, 1 if ssh or the remote command failed on some host, 2 usage.
set -euo pipefail

usage() { sed -n '4,23s/^# \{0,1\}//p' "$0" >&2; exit 2; }
cmd=${1:-}
[ $# = 1 ] || usage
case $cmd in start|stop) ;; -h|--help) awk 'NR > 1 && !/^#/ {exit} NR > 1 {sub(/^# ?/, ""); print}' "$0"; exit 0 ;; *) usage ;; esac

hosts=${HOSTS:-}
[ -n "$hosts" ] || { echo "workers-ssh: set HOSTS=\"host1 host2 ...\"" >&2; exit 2; }
# N and THREADS: decimal without leading zeros (the remote shell's arithmetic would read 010 as
# octal 8 and fail on 08 or 00).
count() {  # count NAME VALUE: VALUE is an integer in 1..1024, or exit 2
  case $2 in
    ''|*[!0-9]*|0*) ;;
    *) [ "${#2}" -le 4 ] && [ "$2" -le 1024 ] && return 0 ;;
  esac
  echo "workers-ssh: $1 must be an integer in 1..1024" >&2
  exit 2
}
n=${N:-1}
count N "$n"
threads=${THREADS:-}
[ -z "$threads" ] || count THREADS "$threads"
# The checkout (scripts/ beside bin/), or for a copy installed by make install in
# PREFIX/share/spacetime-farm/, PREFIX: the hosts need the same path either way.
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
default_root=$(cd "$here/.." && pwd)
[ ! -x "$default_root/bin/stf-worker" ] && [ -x "$here/../../bin/stf-worker" ] && default_root=$(cd "$here/../.." && pwd)
root=${STF_ROOT:-$default_root}
run=${STF_RUN:-/tmp/stf-workers-${USER:-$(id -un)}}
master=${MASTER:-}
if [ "$cmd" = start ] && [ -z "$master" ]; then
  echo "workers-ssh: set MASTER=tcp://HOST:PORT (the master as the hosts see it)" >&2
  exit 2
fi
read -r -a ssh_cmd <<<"${SSH:-ssh -o BatchMode=yes -o ConnectTimeout=10}"

# Local values are single-quoted into the remote text (POSIX sh quoting, not bash's %q, whose
# $'...' a plain sh misreads), so paths and the endpoint arrive intact.
q() { printf "'%s'" "${1//\'/\'\\\'\'}"; }

# The sh text run on one host. Files carry the host's name because STF_RUN may be on a file
# system the hosts share. A pid file's process is ours only while it is an stf-worker: after a
# reboot or a crash its pid may be any other process's, which must be neither taken for a
# running worker nor signalled.
remote_cmd() {  # remote_cmd HOST
  local h=$1 tag
  tag="$(q "$run")/worker-$(q "$h")"
  # shellcheck disable=SC2016  # expanded by the remote sh
  echo 'ours() { [ "$(ps -o comm= -p "$1" 2>/dev/null)" = stf-worker ]; }'
  if [ "$cmd" = start ]; then
    cat <<EOF
set -e; mkdir -p $(q "$run"); cd $(q "$root")
[ -x bin/stf-worker ] || { echo $(q "$h: $root/bin/stf-worker is not built") >&2; exit 1; }
th=$(q "$threads")
if [ -z "\$th" ]; then th=\$(( \$(nproc) / $n )); [ "\$th" -ge 1 ] || th=1; fi
for i in \$(seq 1 $n); do
  pidf=$tag-\$i.pid
  if [ -f "\$pidf" ] && ours "\$(cat "\$pidf")"; then
    echo $(q "$h"): worker \$i already running "(pid \$(cat "\$pidf"))"; continue
  fi
  nohup bin/stf-worker --connect $(q "$master") --name $(q "$h")-\$i --threads "\$th" ${WORKER_ARGS:-} >$tag-\$i.log 2>&1 </dev/null &
  echo \$! >"\$pidf"
  echo $(q "$h"): worker \$i started "(pid \$!, \$th threads)"
done
EOF
  else
    cat <<EOF
for pidf in $tag-*.pid; do
  [ -f "\$pidf" ] || continue
  pid=\$(cat "\$pidf")
  if ours "\$pid" && kill -TERM "\$pid" 2>/dev/null; then
    for t in \$(seq 100); do ours "\$pid" || break; sleep 0.1; done
    ! ours "\$pid" || kill -KILL "\$pid" 2>/dev/null || true
    echo $(q "$h"): stopped pid "\$pid"
  elif [ -n "\$pid" ] && kill -0 "\$pid" 2>/dev/null; then
    echo $(q "$h"): "\$pidf": pid "\$pid" is not an stf-worker any more, left alone
  fi
  rm -f "\$pidf"
done
EOF
  fi
}

fail=0
for h in $hosts; do
  if ! remote_cmd "$h" | "${ssh_cmd[@]}" "$h" "sh -s"; then
    echo "workers-ssh: $cmd on $h failed" >&2
    fail=1
  fi
done
exit $fail
