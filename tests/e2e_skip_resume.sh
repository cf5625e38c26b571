#!/usr/bin/env bash
# tests/e2e_skip_resume.sh: `stf submit --skip-existing` survives a master killed with SIGKILL.
# Some frames of the job are on disk before it is submitted (rendered by stf render with the
# same scene); the master is killed mid-job and started again on its state file; the resumed
# job still leaves out the frames already there (their mtimes stay) and writes the missing
# ones, which match stf render. Temporary frames a crashed writer left (NAME.tmp.PID.N) are
# removed at the restart, and by stf render, when their pid is gone, and only then: a live
# writer's and a file with a similar name stay. A state file of schema version 2 is upgraded in
# place by the master, which runs its queued job. Every wait is bounded and every process
# started here is killed on exit.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
. tests/lib_e2e.sh
watchdog e2e_skip_resume 240
root="$tmp/root"
mkdir -p "$root/out"
ep="ipc://$tmp/m.sock"
scene=(--set image.width=64 --set image.height=48 --set render.spp=48)  # slow enough to kill mid-job
# master LOG: a master in $root on $root/state.db; its pid is in $master.
master() {
  (cd "$root" && exec "$BIN/stf-master" --bind "$ep" --heartbeat-ms 200 --state state.db) \
    >"$tmp/$1" 2>&1 &
  master=$!
  pids+=("$master")
}
frame() { printf '%s/out/a_%04d.exr' "$root" "$1"; }
mtimes() { for f in "$@"; do find "$(frame "$f")" -printf '%f %T@\n'; done; }

# Frames 3, 12, 13 and 19 of 1-20 exist already: 3 comes before the kill, the others after it.
pre=(3 12 13 19)
for f in "${pre[@]}"; do
  (cd "$root" && timeout 60 "$BIN/stf" render --frames "$f" "${scene[@]}" --out out/a_%04d.exr --quiet)
done
check "the frames already there are rendered" 4 "$(find "$root/out" -name 'a_*.exr' | wc -l)"
sleep 0.05   # a rewrite after this would show in the mtimes
before=$(mtimes "${pre[@]}")

master m1.log
"$BIN/stf-worker" --connect "$ep" --heartbeat-ms 200 --name w1 >"$tmp/w.log" 2>&1 &
pids+=("$!")
(cd "$root" && timeout 20 "$BIN/stf" submit --master "$ep" --frames 1-20 "${scene[@]}" \
  --out out/a_%04d.exr --skip-existing) >"$tmp/s.out" 2>&1
check "the job is submitted with --skip-existing" "job=1" "$(cat "$tmp/s.out")"
wait_for 60 test -f "$(frame 2)"
check "frames 1 and 2 are written before the kill" 0 $?
kill -9 "$master"; wait "$master" 2>/dev/null
[ ! -f "$(frame 11)" ]
check "the master is killed before frame 11 is written" 0 $?
grep -q 'job 1 frame 3: .* skipped' "$tmp/m1.log"
check "before the kill, frame 3 was skipped" 0 $?
check "the state file holds the job's --skip-existing" 1 \
  "$(sqlite3 "$root/state.db" 'SELECT flags FROM jobs WHERE id = 1')"

# Leftovers of frame writers: one whose pid is gone, one whose writer lives, and a look-alike.
sh -c 'exit 0' & dead=$!
wait "$dead"
sleep 300 & live=$!
pids+=("$live")
for n in "a_0015.exr.tmp.$dead.0" "a_0015.exr.tmp.$live.0" "a_0015.exr.tmp.$dead.0.part"; do
  echo partial >"$root/out/$n"
done

master m2.log
timeout 120 "$BIN/stf" wait 1 --master "$ep" --timeout 120 >"$tmp/wait.out" 2>&1
check "the resumed job ends done" 0 $?
grep -q "job 1 resumed at frame" "$tmp/m2.log"
check "the restarted master resumes job 1" 0 $?
check "every frame is there" 20 "$(find "$root/out" -name 'a_*.exr' | wc -l)"
check "the frames already there keep their mtimes (not rewritten)" "$before" "$(mtimes "${pre[@]}")"
check "after the restart, frames 12, 13 and 19 are skipped" "12 13 19" \
  "$(grep -o 'job 1 frame [0-9]*: .* skipped' "$tmp/m2.log" | awk '{printf "%s%s", s, $4; s=" "}' | tr -d :)"
grep -q 'job 1 frame 3: .* skipped' "$tmp/m2.log"
check "frame 3, skipped before the kill, is not looked at again" 1 $?
check "the store counts the four as skipped, the other 16 as written" "0 16
1 4" "$(sqlite3 -separator ' ' "$root/state.db" 'SELECT skipped, count(*) FROM frames WHERE job = 1 GROUP BY skipped')"
[ ! -e "$root/out/a_0015.exr.tmp.$dead.0" ]
check "the restart removes the temporary frame of a writer that is gone" 0 $?
grep -q "removed $root/out/a_0015.exr.tmp.$dead.0: a temporary frame" "$tmp/m2.log"
check "and logs it" 0 $?
[ -f "$root/out/a_0015.exr.tmp.$live.0" ] && [ -f "$root/out/a_0015.exr.tmp.$dead.0.part" ]
check "a live writer's temporary and a look-alike stay" 0 $?
check "nothing else is removed" 1 "$(grep -c 'a temporary frame' "$tmp/m2.log")"

mkdir -p "$root/r"
for n in "r_0001.exr.tmp.$dead.3" "r_0001.exr.tmp.$live.3" "r_0001.exr.tmp.$dead.3x"; do
  echo partial >"$root/r/$n"
done
(cd "$root" && timeout 60 "$BIN/stf" render --frames 1 "${scene[@]}" --out r/r_%04d.exr --quiet) 2>"$tmp/render.err"
check "stf render with leftovers: exit 0" 0 $?
check "stf render removes only the dead writer's temporary" \
  "r_0001.exr r_0001.exr.tmp.$dead.3x r_0001.exr.tmp.$live.3" "$(ls "$root/r" | tr '\n' ' ' | sed 's/ $//')"
grep -q "removed r/r_0001.exr.tmp.$dead.3: a temporary frame" "$tmp/render.err"
check "and says so" 0 $?

(cd "$root" && timeout 60 "$BIN/stf" render --frames 11-11 "${scene[@]}" --out ref/a_%04d.exr --quiet)
same_frames "$root/out/a" "$root/ref/a" 11 11
check "a frame written after the restart matches stf render" 0 $?

# A state file an older master (schema version 2) left, with a queued job: the master upgrades
# it in place, says so, and runs the job.
kill -9 "$master"; wait "$master" 2>/dev/null
rm -f "$root"/state.db*
{ cat tests/store/v1.sql tests/store/v2.sql
  cat <<SQL
PRAGMA journal_mode = WAL;
PRAGMA user_version = 2;
UPDATE meta SET value = 8 WHERE key = 'next_job_id';
INSERT INTO jobs (id, priority, scene, first_frame, last_frame, output, state, submitted)
  VALUES (7, 0, '[image]
width = 16
height = 12
', 1, 2, '$root/old/o_%d.exr', 'queued', 1000);
SQL
} | sqlite3 "$root/state.db" >/dev/null
master m3.log
timeout 60 "$BIN/stf" wait 7 --master "$ep" --timeout 60 >/dev/null 2>&1
check "a queued job from a version-2 state file runs" 0 $?
schema=$(sed -n 's/^#define STORE_SCHEMA_VERSION \([0-9]*\).*/\1/p' master/store.h)
grep -q "state state.db: schema upgraded from version 2 to $schema" "$tmp/m3.log"
check "the master says it upgraded the file" 0 $?
check "the file is at version $schema, the job done with its flags 0 and no frame list" "$schema done|0|" \
  "$(sqlite3 "$root/state.db" 'PRAGMA user_version' 'SELECT state, flags, frames FROM jobs WHERE id = 7' | tr '\n' ' ' | sed 's/ $//')"
check "both frames are written" 2 "$(find "$root/old" -name 'o_*.exr' | wc -l)"

[ "$fail" = 0 ] && echo "e2e_skip_resume: all passed" || { echo "e2e_skip_resume: FAILED"; tail -n 5 "$tmp"/*.log; }
exit "$fail"
