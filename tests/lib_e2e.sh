# tests/lib_e2e.sh: what the end-to-end scripts share, sourced once they are at the top of the
# checkout: a temporary folder $tmp, the array pids of processes to kill on exit (with SIGKILL,
# then reaped), and the watchdog, check, exited, wait_for and same_frames helpers. Not a test itself (tests/run.sh runs e2e_*.sh).
tmp=$(mktemp -d)
pids=()
# shellcheck disable=SC2317  # called from the EXIT trap
e2e_cleanup() {
  local p
  for p in "${pids[@]}"; do kill -9 "$p" 2>/dev/null; done
  for p in "${pids[@]}"; do { wait "$p"; } 2>/dev/null; done
  rm -rf "$tmp"
}
trap e2e_cleanup EXIT
trap 'exit 1' INT TERM HUP
fail=0
check() {  # check NAME EXPECTED ACTUAL
  if [ "$2" = "$3" ]; then echo "ok   $1"; else echo "FAIL $1: expected $2, got $3"; fail=1; fi
}
# exited PID: gone, or a zombie none of whose threads is left. A multi-threaded process whose
# leader has exited (SIGKILL reaches the threads one by one) shows Z while its other threads
# still tear down and hold its files, its state file's flock too: only once the last of them is
# released (Threads: 1, the zombie leader) are its descriptors closed. Read from /proc, once:
# ps's Z alone said "gone" in that window (tests/e2e_lib.sh).
exited() {
  local stat threads
  [ -n "$1" ] || return 0              # no pid: nothing runs (/proc//stat is the system's)
  stat=$(cat "/proc/$1/stat" 2>/dev/null) || return 0
  stat=${stat##*) }                    # the state follows the name, which may hold ") "
  [ "${stat%% *}" = Z ] || return 1
  threads=$(awk '$1 == "Threads:" {print $2}' "/proc/$1/status" 2>/dev/null) || return 0
  [ "${threads:-1}" = 1 ]
}
# wait_for SECONDS COMMAND...: polls COMMAND every 20 ms; 0 once it succeeds, 1 on the deadline.
wait_for() {
  local end=$(( $(date +%s%N) + ${1%.*} * 1000000000 )); shift
  while ! "$@" >/dev/null 2>&1; do
    [ "$(date +%s%N)" -lt "$end" ] || return 1
    sleep 0.02
  done
}
# same_frames PREFIX_A PREFIX_B FIRST LAST: every frame PREFIX_%04d.exr pixel-identical (zero
# tolerance)?
same_frames() {
  local f
  for f in $(seq "$3" "$4"); do
    idiff -fail 0 -failpercent 0 -warn 0 "$(printf "%s_%04d.exr" "$1" "$f")" \
      "$(printf "%s_%04d.exr" "$2" "$f")" >"$tmp/idiff.out" 2>&1 || return 1
  done
}
# watchdog NAME SECONDS: TERMs this script if it is still running after SECONDS (the watcher is
# in pids, so it is killed on exit like everything else). Its short sleeps have their output
# closed, so that killing it leaves nothing holding a pipe.
watchdog() {
  local n=$(( $2 * 10 ))
  ( for _ in $(seq "$n"); do sleep 0.1 >/dev/null 2>&1; kill -0 $$ 2>/dev/null || exit 0; done
    echo "$1: watchdog: over $2 s, giving up" >&2; kill -TERM $$ ) &
  pids+=("$!")
}
