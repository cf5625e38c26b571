#!/usr/bin/env bash
# tests/e2e_outroot_race.sh: the master writes frames by handle. For several seconds a swapper
# replaces the output's directory by a symlink to a folder outside --out-root and back, plants
# symlinks to it where frame folders, final names and temporaries will go, while jobs keep
# writing frames there; nothing may appear outside the root. Frames refused for a symlink fail
# their job, so jobs are submitted again until the time is up; the race must have been run
# (frames written, and frames refused). Every wait is bounded; every process is killed on exit.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
. tests/lib_e2e.sh
watchdog e2e_outroot_race 120
root="$tmp/root"
outside="$tmp/outside"
mkdir -p "$root/d" "$root/p" "$outside"
ep="ipc://$tmp/m.sock"
"$BIN/stf-master" --bind "$ep" --state :memory: --out-root "$root" --heartbeat-ms 200 >"$tmp/m.log" 2>&1 &
master=$!
pids+=("$master")
"$BIN/stf-worker" --connect "$ep" --heartbeat-ms 200 --threads 1 >"$tmp/w.log" 2>&1 &
pids+=("$!")
stf() { timeout 20 "$BIN/stf" "$@" --master "$ep"; }
wait_for 10 stf status
check "the master answers" 0 $?
cat >"$tmp/swap.py" <<'PY'
import os, sys, time
root, outside, pid, seconds = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
d, real = os.path.join(root, "d"), os.path.join(root, "d.real")
def quiet(f, *a):
    try: f(*a)
    except OSError: pass
end, rounds = time.time() + seconds, 0
while time.time() < end:
    rounds += 1
    away = "%s.%d" % (real, rounds)
    try:
        os.rename(d, away)                     # the output folder becomes a link out...
        os.symlink(outside, d)
        os.unlink(d)                           # ...and back (unless the master made a new one)
        os.rename(away, d)
    except OSError:
        pass
    k = rounds % 40
    # frame folders of the per-frame pattern, final names and temporaries, as links out
    for link in (os.path.join(root, "p", "%06d" % k), os.path.join(d, "f_%06d.png" % k),
                 os.path.join(d, "f_%06d.png.tmp.%s.%d" % (k, pid, rounds % 20))):
        quiet(os.symlink, os.path.join(outside, "x%d" % k), link)
    if rounds % 3 == 0:
        quiet(os.unlink, os.path.join(root, "p", "%06d" % k))
quiet(os.unlink, d) if os.path.islink(d) else None
print(rounds)
PY
# The race starts once a first job writes frames, so that the worker is under way.
stf submit --set image.width=8 --set image.height=8 --set render.spp=1 --frames 1-3 \
  --out "$root/d/w_%06d.png" --wait >/dev/null
check "a first job writes its frames" 0 $?
python3 "$tmp/swap.py" "$root" "$outside" "$master" 6 >"$tmp/swap.out" 2>&1 &
swapper=$!
pids+=("$swapper")
jobs=0
small=(--set image.width=8 --set image.height=8 --set render.spp=1 --frames 1-40)
while kill -0 "$swapper" 2>/dev/null; do
  if ! stf status 2>/dev/null | grep -q 'state=running'; then
    stf submit "${small[@]}" --out "$root/d/f_%06d.png" >/dev/null 2>&1 && jobs=$((jobs + 1))
    stf submit "${small[@]}" --out "$root/p/%06d/f.png" >/dev/null 2>&1 && jobs=$((jobs + 1))
  fi
  stf status >/dev/null 2>&1
done
wait "$swapper"
echo "     ($(cat "$tmp/swap.out") swap rounds, $jobs jobs submitted)"
written=$(grep -c ' frame [0-9]*: .* -> .*/[fp]' "$tmp/m.log")
refused=$(grep -Ec 'error: job [0-9]+: .*(a symlink \(refused\)|outside the output root|cannot resolve)' "$tmp/m.log")
echo "     ($written frames written, $refused refused for a symlink)"
check "frames were written during the race" 1 "$([ "$written" -gt 0 ] && echo 1)"
check "and frames were refused for a symlink (the race was run)" 1 "$([ "$refused" -gt 0 ] && echo 1)"
found=$(find "$outside" -mindepth 1 | head -5)
check "nothing appeared outside the root" "" "$found"
kill -0 "$master"
check "the master is still running" 0 $?

[ $fail = 0 ] && echo "e2e_outroot_race: all passed" || { echo "e2e_outroot_race: FAILED; logs:"; tail -n 20 "$tmp"/m.log; }
exit $fail
