#!/usr/bin/env bash
# tests/e2e_resume.sh: the master's state file. A master killed with SIGKILL in the middle of a
# job and started again on the same file resumes it at its first unwritten frame, without
# rendering the written frames again (their mtimes stay); the queued job stays queued; stf wait
# rides through the restart, and ends with the job's exit code (0 done, 4 cancelled after the
# restart); job ids are never reused; the frames match stf render. Bad state
# files (not SQLite, newer schema, corrupt, held by a live master) are refused and left
# untouched; outputs outside --out-root are refused with nothing created. The default state file
# is ./stf-master.db, and --state :memory: keeps nothing. Every wait is bounded
# and every process started here is killed on exit.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
. tests/lib_e2e.sh
root="$tmp/root"
mkdir -p "$root"
ep="ipc://$tmp/m.sock"
scene=(--set image.width=64 --set image.height=48 --set render.spp=48)  # frames slow enough to kill mid-job
# master LOG [ARGS...]: a master in $root on $root/state.db; its pid is in $master.
master() {
  local log=$1; shift
  (cd "$root" && exec "$BIN/stf-master" --bind "$ep" --heartbeat-ms 200 --state state.db "$@") \
    >"$tmp/$log" 2>&1 &
  master=$!
  pids+=("$master")
}
frames_written() { find "$root/out" -name 'a_*.exr' 2>/dev/null | wc -l; }
mtimes() { find "$root/out" -name 'a_*.exr' -printf '%f %T@\n' | sort; }

master m1.log
"$BIN/stf-worker" --connect "$ep" --heartbeat-ms 200 --name w1 >"$tmp/w.log" 2>&1 &
pids+=("$!")
(cd "$root" && "$BIN/stf" submit --master "$ep" --frames 1-40 "${scene[@]}" \
  --out out/a_%04d.exr) >"$tmp/s1.out" 2>&1
check "job 1 is submitted" "job=1" "$(cat "$tmp/s1.out")"
(cd "$root" && exec "$BIN/stf" submit --master "$ep" --frames 1-2 "${scene[@]}" \
  --set scene.name=shot_b --out out/b_%04d.exr --wait) >"$tmp/s2.out" 2>&1 &
submitter=$!
pids+=("$submitter")
for _ in $(seq 100); do grep -q 'job=2' "$tmp/s2.out" 2>/dev/null && break; sleep 0.05; done
check "job 2 is queued behind it" "job=2" "$(head -1 "$tmp/s2.out")"
"$BIN/stf" wait 1 --master "$ep" --timeout 120 >"$tmp/wait.out" 2>"$tmp/wait.err" &
waiter=$!
pids+=("$waiter")
for _ in $(seq 300); do [ "$(frames_written)" -ge 6 ] && break; sleep 0.05; done
kill -9 "$master"; wait "$master" 2>/dev/null
n=$(frames_written)
[ "$n" -ge 6 ] && [ "$n" -lt 40 ]
check "the master is killed in the middle of job 1 ($n of 40 frames)" 0 $?
before=$(mtimes)
gap=1   # the first frame without a file at the kill (two frames are in flight: not always n + 1)
while [ -f "$root/out/a_$(printf %04d $gap).exr" ]; do gap=$((gap + 1)); done
bad=0
for f in "$root"/out/a_*.exr; do iinfo "$f" >/dev/null 2>&1 || bad=$((bad + 1)); done
check "no frame under its name is truncated" 0 "$bad"

sleep 0.5
master m2.log
wait "$waiter"
check "stf wait rides through the restart and ends with the job's exit code" 0 $?
grep -q 'state=done' "$tmp/wait.out"
check "and prints state=done" 0 $?
grep -q "job 1 resumed at frame" "$tmp/m2.log"
check "the restarted master resumes job 1" 0 $?
check "every frame of job 1 is written" 40 "$(frames_written)"
after=$(mtimes)
changed=$(join <(echo "$before") <(echo "$after") | awk '$2 != $3' | wc -l)
check "frames written before the kill are not rendered again (mtimes kept)" 0 "$changed"
check "none of them is missing" "$(echo "$before" | wc -l)" "$(join <(echo "$before") <(echo "$after") | wc -l)"
# The frames' own lines ("job 1 frame N: T s, ..."), not the line that settles a frame renamed
# into place just before the kill ("job 1 frame N: PATH was renamed ..."), which names a frame
# that is not rendered again.
first_new=$(sed -n 's/.*job 1 frame \([0-9]*\): [0-9.]* s, .*/\1/p' "$tmp/m2.log" | head -1)
check "the first frame rendered after the restart is the first unwritten one" "$gap" "${first_new:-none}"
wait "$submitter"
check "submit --wait of the queued job 2 rides through the restart too" 0 $?
check "job 2 stayed queued and ran after the restart" "state=done" "$(tail -1 "$tmp/s2.out")"
"$BIN/stf" status 1 --master "$ep" --json >"$tmp/st1.json" 2>&1
python3 - "$tmp/st1.json" "$(sqlite3 "$root/state.db" 'SELECT submitted, started FROM jobs WHERE id = 1')" <<'PY'
import datetime, json, sys
d = json.load(open(sys.argv[1]))
unix = lambda k: datetime.datetime.fromisoformat(d[k].replace("Z", "+00:00")).timestamp()
sub, start = (float(x) for x in sys.argv[2].split("|"))
ok = abs(unix("submitted") - sub) < 0.002 and abs(unix("started") - start) < 0.002
ok or print("status", d["submitted"], d["started"], "stored", sub, start, file=sys.stderr)
sys.exit(0 if ok else 1)
PY
check "job 1 keeps its stored submit and start times through the restart" 0 $?
(cd "$root" && "$BIN/stf" render --frames 39-40 "${scene[@]}" --out ref/a_%04d.exr --quiet)
same=0
for f in 0039 0040 "$(printf %04d "$((n - 1))")"; do
  [ -f "$root/ref/a_$f.exr" ] || (cd "$root" && "$BIN/stf" render --frames "$((10#$f))" "${scene[@]}" --out ref/a_%04d.exr --quiet)
  idiff -q "$root/out/a_$f.exr" "$root/ref/a_$f.exr" >/dev/null 2>&1 && same=$((same + 1))
done
check "frames before and after the restart match stf render pixel for pixel" 3 "$same"

# Ids are never reused, even across restarts with the old jobs forgotten.
kill -9 "$master"; wait "$master" 2>/dev/null
master m3.log --keep-jobs 1
check "an ended job keeps its scene's name through a restart" "scene=shot_b" \
  "$("$BIN/stf" status 2 --master "$ep" 2>&1 | grep '^scene=')"
(cd "$root" && "$BIN/stf" submit --master "$ep" --frames 1 "${scene[@]}" --out out/c.exr --wait \
  --timeout 20) >"$tmp/s3.out" 2>&1
check "a job submitted after two restarts gets a new id" "job=3" "$(head -1 "$tmp/s3.out")"
"$BIN/stf" status 1 --master "$ep" >/dev/null 2>&1
check "a job forgotten by --keep-jobs stays unknown" 6 $?
check "and is gone from the state file" 0 "$(sqlite3 "$root/state.db" 'SELECT count(*) FROM jobs WHERE id = 1')"
check "the events of job 3 are in the state file" "submitted started frame done" \
  "$(sqlite3 "$root/state.db" 'SELECT kind FROM events WHERE job = 3 ORDER BY seq' | tr '\n' ' ' | sed 's/ $//')"

# The job's real exit code, not only 0: a waiter that rides through a restart on a job that is
# cancelled after it exits 4.
(cd "$root" && "$BIN/stf" submit --master "$ep" --frames 1-40 "${scene[@]}" --out out/d_%04d.exr) \
  >"$tmp/s4.out" 2>&1
check "job 4 is submitted" "job=4" "$(cat "$tmp/s4.out")"
"$BIN/stf" wait 4 --master "$ep" --timeout 60 >"$tmp/wait4.out" 2>"$tmp/wait4.err" &
waiter=$!
pids+=("$waiter")
wait_for 60 test -f "$root/out/d_0002.exr"
kill -9 "$master"; wait "$master" 2>/dev/null
master m3b.log --keep-jobs 1
timeout 20 "$BIN/stf" cancel 4 --master "$ep" --timeout 10 >/dev/null 2>&1
check "job 4 is cancelled by the restarted master" 0 $?
wait "$waiter"
check "stf wait 4 rides through the restart and exits 4 (cancelled)" 4 $?
check "and prints state=cancelled" "state=cancelled" "$(head -1 "$tmp/wait4.out")"

# A frame list survives a restart: the resumed job renders only the list's frames.
(cd "$root" && "$BIN/stf" submit --master "$ep" --frames 1-25x3 "${scene[@]}" --out out/l_%04d.exr) \
  >"$tmp/s5.out" 2>&1
job5=$(sed -n 's/^job=//p' "$tmp/s5.out")
wait_for 60 test -f "$root/out/l_0004.exr"
kill -9 "$master"; wait "$master" 2>/dev/null
master m3c.log --keep-jobs 1
timeout 120 "$BIN/stf" wait "$job5" --master "$ep" >/dev/null 2>&1
check "a job with a frame list resumes after a restart and ends done" 0 $?
check "with the list's frames only: 1 4 7 ... 25" "1 4 7 10 13 16 19 22 25" \
  "$(find "$root/out" -name 'l_*.exr' -printf '%f\n' | sed 's/l_0*\([0-9]*\).exr/\1/' | sort -n | xargs)"

# A second master on a file a live master holds.
(cd "$root" && timeout 10 "$BIN/stf-master" --bind "ipc://$tmp/m2.sock" --state state.db) >"$tmp/second.log" 2>&1
check "a second master on a held state file exits 1" 1 $?
grep -q 'state.db: in use by another running stf-master' "$tmp/second.log"
check "naming the file" 0 $?

# Outputs outside the root: nothing is created anywhere.
mkdir -p "$tmp/outside"
ln -s "$tmp/outside" "$root/link"
for out in "$tmp/outside/new/x_%04d.exr" "../outside/new/x_%04d.exr" "out/../../outside/new/x.exr" \
           "link/new/x_%04d.exr" "out/nodir/../../../outside/x.exr"; do
  (cd "$root" && timeout 20 "$BIN/stf" submit --master "$ep" --frames 1 "${scene[@]}" --out "$out") \
    >"$tmp/sub.out" 2>"$tmp/sub.err"
  check "--out $out is refused (exit 2)" 2 $?
  grep -q 'outside the output root' "$tmp/sub.err"
  check "with a message" 0 $?
  case $out in  # the resolved folder is named only when it is another
    /*) grep -q "outside the output root [^ ]* (the master's --out-root)\$" "$tmp/sub.err"
        check "  that names --out-root and no resolved folder" 0 $? ;;
    link/*) grep -q "(the master's --out-root; [^ ]*/link is [^ ]*/outside)\$" "$tmp/sub.err"
        check "  that names the folder the link resolves to" 0 $? ;;
  esac
done
# A folder named by a frame number between the first and the last, a link out: the check
# before each write refuses it, and the job fails with nothing written there.
mkdir -p "$root/out/p"
ln -s "$tmp/outside" "$root/out/p/0002"
(cd "$root" && timeout 60 "$BIN/stf" submit --master "$ep" --frames 1-3 "${scene[@]}" \
  --out 'out/p/%04d/f.exr' --wait --timeout 50) >"$tmp/sub.out" 2>"$tmp/sub.err"
check "a frame's folder that links out fails the job (exit 3)" 3 $?
grep -q 'out/p/0002/f.exr: outside the output root' "$tmp/sub.err"
check "with a message naming the frame" 0 $?
check "nothing was created outside the root" "" "$(ls -A "$tmp/outside")"
check "nor inside it" "" "$(ls -d "$root"/out/nodir 2>/dev/null)"
mkdir -p "$root/sub"
(cd "$root/sub" && timeout 20 "$BIN/stf" submit --master "$ep" --frames 1 "${scene[@]}" --out deep/x.exr --wait --timeout 20) >/dev/null 2>&1
check "a relative pattern from a directory under the root works" 0 $?
[ -f "$root/sub/deep/x.exr" ]
check "and writes there" 0 $?

# Bad state files: exit 1 naming the file, and the file is left as it was.
kill -9 "$master"; wait "$master" 2>/dev/null
echo "not a database at all, just some text long enough" >"$tmp/text.db"
cp "$root/state.db" "$tmp/newer.db"
sqlite3 "$tmp/newer.db" 'PRAGMA user_version = 99'
cp "$root/state.db" "$tmp/corrupt.db"
pages=$(sqlite3 "$tmp/corrupt.db" 'PRAGMA page_count')
printf 'garbage%.0s' $(seq 500) | dd of="$tmp/corrupt.db" bs=1 seek=$((4096 * (pages / 2) + 100)) conv=notrunc 2>/dev/null
sqlite3 "$tmp/other.db" 'CREATE TABLE t (x)'
for f in text newer corrupt other; do
  cp "$tmp/$f.db" "$tmp/$f.copy"
  timeout 10 "$BIN/stf-master" --bind "ipc://$tmp/bad.sock" --state "$tmp/$f.db" >"$tmp/$f.log" 2>&1
  check "state file $f: exit 1" 1 $?
  check "state file $f: one line" 1 "$(wc -l <"$tmp/$f.log")"
  grep -q "$tmp/$f.db" "$tmp/$f.log"
  check "state file $f: the message names the file" 0 $?
  cmp -s "$tmp/$f.db" "$tmp/$f.copy"
  check "state file $f: left untouched" 0 $?
done

# The crash window between a frame's rename and its row: the frame was pending, and its path now
# holds a new file, so the restarted master counts it written and does not render it again.
sqlite3 "$root/state.db" "INSERT INTO jobs (id, priority, scene, first_frame, last_frame, output,
  state, message, submitted) SELECT 10, 0, scene, 1, 2, '$root/out/p_%04d.exr', 'running', '', 0
  FROM jobs WHERE id = (SELECT max(id) FROM jobs);
  INSERT INTO pending_frames (job, frame, path, prev_ino, prev_mtime_ns)
  VALUES (10, 1, '$root/out/p_0001.exr', 0, 0)"
check "a job with a frame pending at the crash is in the state file" 0 $?
cp "$root/out/a_0001.exr" "$root/out/p_0001.exr"
pending_mtime=$(find "$root/out" -name p_0001.exr -printf '%T@')
master m4.log
timeout 60 "$BIN/stf" wait 10 --master "$ep" --timeout 60 >/dev/null 2>&1
check "the job ends done" 0 $?
grep -q "job 10 frame 1: .* renamed into place before the crash: written" "$tmp/m4.log"
check "the pending frame counts as written" 0 $?
check "and is not rendered again" "$pending_mtime" "$(find "$root/out" -name p_0001.exr -printf '%T@')"
[ -f "$root/out/p_0002.exr" ]
check "the other frame is rendered" 0 $?
kill -9 "$master"; wait "$master" 2>/dev/null

# Without --state the master keeps its jobs in stf-master.db in its working directory (WAL, the
# current schema); --state :memory: keeps nothing, in no file.
mkdir -p "$tmp/def" "$tmp/mem"
(cd "$tmp/def" && exec "$BIN/stf-master" --bind "ipc://$tmp/def.sock") >"$tmp/def.log" 2>&1 &
master=$!
pids+=("$master")
(cd "$tmp/def" && "$BIN/stf" submit --master "ipc://$tmp/def.sock" --frames 1 "${scene[@]}" \
  --out d.exr) >/dev/null 2>&1
check "a master without --state takes a job" 0 $?
schema=$(sed -n 's/^#define STORE_SCHEMA_VERSION \([0-9]*\).*/\1/p' master/store.h)
check "into ./stf-master.db, WAL, schema $schema" "1 wal $schema" "$(sqlite3 "$tmp/def/stf-master.db" \
  'SELECT count(*) FROM jobs; PRAGMA journal_mode; PRAGMA user_version' | tr '\n' ' ' | sed 's/ $//')"
kill -9 "$master"; wait "$master" 2>/dev/null
for run in 1 2; do
  (cd "$tmp/mem" && exec "$BIN/stf-master" --bind "ipc://$tmp/mem.sock" --state :memory:) \
    >"$tmp/mem$run.log" 2>&1 &
  master=$!
  pids+=("$master")
  if [ $run = 1 ]; then
    (cd "$tmp/mem" && "$BIN/stf" submit --master "ipc://$tmp/mem.sock" --frames 1 "${scene[@]}" \
      --out out/m.exr) >/dev/null 2>&1
    check "a master on --state :memory: takes a job" 0 $?
  else
    "$BIN/stf" status 1 --master "ipc://$tmp/mem.sock" --timeout 10 >/dev/null 2>&1
    check "and after a restart knows no job" 6 $?
  fi
  kill -9 "$master"; wait "$master" 2>/dev/null
done
check "no file is left by --state :memory:" "" "$(find "$tmp/mem" -type f)"

[ "$fail" = 0 ] && echo "e2e_resume: all passed" || { echo "e2e_resume: FAILED"; tail -n 5 "$tmp"/*.log "$tmp"/*.err; }
exit "$fail"
