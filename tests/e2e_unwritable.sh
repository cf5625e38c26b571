#!/usr/bin/env bash
# tests/e2e_unwritable.sh: one check for an output that cannot be written (cli_check_writable),
# made before any work by stf render, stf particles, stf submit --check and the master's SUBMIT.
# For each unwritable path, all four exit 2 with the same "PATH: cannot write: WHY" (the master's
# refusal after "master refused the job: ") and leave nothing behind; a writable path that needs
# new directories passes all four, and only a real write makes the directories. A frame write
# that fails mid-job is retried a bounded number of times before the job fails, and leaves no
# temporary behind once it succeeds.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
for p in stf stf-master; do
  [ -x "$BIN/$p" ] || { echo "e2e_unwritable: $BIN/$p not built"; exit 1; }
done
. tests/lib_e2e.sh
watchdog e2e_unwritable 240

# Root writes through permission bits (CAP_DAC_OVERRIDE): as root, every process here runs
# without that capability, so that a mode-0555 directory refuses it as it refuses anyone else.
as=()
if [ "$(id -u)" = 0 ]; then as=(setpriv --bounding-set=-dac_override,-dac_read_search); fi
stf() { "${as[@]}" "$BIN/stf" "$@"; }
small=(--frames 1 --set image.width=16 --set image.height=12 --set render.spp=1)

ep="ipc://$tmp/m.sock"
"${as[@]}" "$BIN/stf-master" --bind "$ep" --state :memory: --out-root / >"$tmp/master.log" 2>&1 &
pids+=("$!")
wait_for 10 "$BIN/stf" workers --master "$ep" --timeout 0.5
check "the master answers" 0 $?

touch "$tmp/file"
mkdir "$tmp/taken_1.png" "$tmp/taken_1.csv" "$tmp/ro"
chmod 0555 "$tmp/ro"
"${as[@]}" touch "$tmp/ro/probe" 2>/dev/null
check "the read-only directory refuses this test's processes" 1 $?
# Each unwritable pattern (without its extension), and the reason every command must give.
cases=(
  "/proc/stf_x_%d|No such file or directory"          # no file can be made in /proc
  "/proc/stf_nodir/x_%d|No such file or directory"    # a missing directory that cannot be made
  "/sys/stf_x_%d|Permission denied"                   # sysfs refuses root too
  "$tmp/file/x_%d|Not a directory"                    # a regular file where the directory goes
  "$tmp/file/sub/x_%d|Not a directory"                # ... with a missing directory below it
  "$tmp/taken_%d|is a directory"                      # a directory with the frame's name
  "$tmp/ro/x_%d|Permission denied"                    # a read-only directory
  "$tmp/ro/new/x_%d|Permission denied"                # a missing directory in a read-only one
)
for c in "${cases[@]}"; do
  pat=${c%%|*}
  why=${c#*|}
  for ext in png csv; do
    want="$(printf "$pat" 1).$ext: cannot write: $why"
    if [ $ext = csv ]; then
      stf particles "${small[@]}" --out "$pat.csv" >/dev/null 2>"$tmp/err"
      check "particles $pat.csv: exit 2" 2 $?
      check "particles $pat.csv: the message" "stf: error: $want" "$(cat "$tmp/err")"
      continue
    fi
    stf render "${small[@]}" --out "$pat.png" --quiet >/dev/null 2>"$tmp/err"
    check "render $pat.png: exit 2" 2 $?
    check "render $pat.png: the message" "stf: error: $want" "$(cat "$tmp/err")"
    stf submit "${small[@]}" --out "$pat.png" --check >"$tmp/out" 2>"$tmp/err"
    check "submit --check $pat.png: exit 2" 2 $?
    check "submit --check $pat.png: the message" "stf: error: $want" "$(cat "$tmp/err")"
    check "submit --check $pat.png: no check=ok" "" "$(cat "$tmp/out")"
    stf submit "${small[@]}" --out "$pat.png" --master "$ep" >"$tmp/out" 2>"$tmp/err"
    check "submit $pat.png: exit 2" 2 $?
    check "submit $pat.png: the master's message" "stf: error: master refused the job: $want" \
      "$(cat "$tmp/err")"
    check "submit $pat.png: no job" "" "$(cat "$tmp/out")"
  done
done
# --json: the same message in the error document.
stf submit "${small[@]}" --out "$tmp/ro/x_%d.png" --check --json >"$tmp/out" 2>/dev/null
check "submit --check --json: exit 2" 2 $?
python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); sys.exit(0 if d=={"error":sys.argv[2]+"/ro/x_1.png: cannot write: Permission denied","exit":2} else 1)' \
  "$tmp/out" "$tmp"
check "submit --check --json: the message and exit 2 in the document" 0 $?
# Nothing was left behind: no probe, no directory, no file, no job.
check "nothing written in the read-only directory" "" "$(ls -A "$tmp/ro")"
check "the file is still a file" 1 "$([ -f "$tmp/file" ] && echo 1)"
stf status --master "$ep" 2>"$tmp/err" >"$tmp/out"
check "the master made no job" "stf: no jobs on $ep" "$(cat "$tmp/err")"

# A writable output below directories that do not exist yet: every check passes and creates
# nothing; the render then makes them.
new="$tmp/new/a/x_%d"
stf submit "${small[@]}" --out "$new.png" --check --master "$ep" >"$tmp/out" 2>&1
check "submit --check to new directories: exit 0" 0 $?
check "submit --check to new directories: check=ok, the master's too" "1 1" \
  "$(grep -c '^check=ok$' "$tmp/out") $(grep -c '^master_check=ok$' "$tmp/out")"
stf submit "${small[@]}" --out "$new.png" --master "$ep" >"$tmp/out" 2>&1
check "submit to new directories: queued" "job=1" "$(cat "$tmp/out")"
check "the checks made no directory" 0 "$(ls -d "$tmp/new" 2>/dev/null | wc -l)"
stf particles "${small[@]}" --out "$new.csv" >/dev/null 2>&1
check "particles to new directories: exit 0" 0 $?
stf render "${small[@]}" --out "$new.png" --quiet >/dev/null 2>&1
check "render to new directories: exit 0" 0 $?
check "the writes made the directories, and left no probe" "x_1.csv x_1.png" \
  "$(ls -A "$tmp/new/a" | xargs)"

# A frame write that fails mid-job is retried (after 1, 2, 4 s) before the job fails: frame 2's
# folder is read-only, then made writable once the master has said the write failed.
"${as[@]}" "$BIN/stf-worker" --connect "$ep" --name w1 >"$tmp/w1.log" 2>&1 &
pids+=("$!")
mkdir -p "$tmp/rw/2" "$tmp/rw2/2"
chmod 0555 "$tmp/rw/2" "$tmp/rw2/2"
job=$(stf submit --frames 1-3 --set image.width=16 --set image.height=12 --set render.spp=1 \
      --out "$tmp/rw/%d/x.png" --master "$ep" | sed 's/^job=//')
wait_for 30 grep -q "job $job: write failed: frame 2: .*attempt 2 of 4 in 1 s" "$tmp/master.log"
check "a failed frame write is retried, and the master says so" 0 $?
chmod 0755 "$tmp/rw/2"
timeout 30 "$BIN/stf" wait "$job" --master "$ep" >/dev/null 2>&1
check "once the folder is writable again the job ends done" 0 $?
check "with every frame written" 3 "$(ls "$tmp"/rw/*/x.png | wc -l)"
check "the job's log has the failed write" 1 "$(stf logs "$job" --master "$ep" | grep -c ' write_failed frame 2: ')"
# A write that keeps failing: the job fails after 4 attempts, saying so.
job=$(stf submit --frames 1-3 --set image.width=16 --set image.height=12 --set render.spp=1 \
      --out "$tmp/rw2/%d/x.png" --master "$ep" | sed 's/^job=//')
timeout 60 "$BIN/stf" wait "$job" --master "$ep" >"$tmp/rw2.out" 2>/dev/null
check "a write that keeps failing fails the job (exit 3)" 3 $?
grep -q "^message=.*rw2/2/x.png.* (4 attempts)$" "$tmp/rw2.out"
check "after 4 attempts, named in its message" 0 $?
check "3 retries in the log" 3 "$(grep -c "job $job: write failed: frame 2" "$tmp/master.log")"

# A write that fails after its temporary was made (the folder made immutable between the
# temporary's creation and its rename: the rename and the unlink are refused alike) is retried,
# and once the folder can be changed again the temporary is gone, the job done. The folder is
# made immutable as soon as a temporary shows up; it is caught when the temporary is still
# there once the folder is immutable (it can no longer be renamed), else the folder is freed
# and the next frame's write is tried.
if [ "$(id -u)" = 0 ] && command -v chattr >/dev/null; then
  imm=$tmp/imm
  mkdir "$imm"
  trap 'chattr -i "$imm" 2>/dev/null; e2e_cleanup' EXIT
  cat >"$tmp/catch.py" <<'PY'
import fcntl, os, struct, sys, time
d, end = sys.argv[1], time.time() + float(sys.argv[2])
GET, SET, IMMUTABLE = 0x80086601, 0x40086602, 0x10   # FS_IOC_GETFLAGS, FS_IOC_SETFLAGS
fd = os.open(d, os.O_RDONLY | os.O_DIRECTORY)
def immutable(on):
    f = struct.unpack("i", fcntl.ioctl(fd, GET, bytes(4)))[0]
    fcntl.ioctl(fd, SET, struct.pack("i", f | IMMUTABLE if on else f & ~IMMUTABLE))
tmps = lambda: [n for n in os.listdir(d) if ".tmp." in n]
while time.time() < end:
    if tmps():
        immutable(True)
        if tmps():
            print(tmps()[0])
            sys.exit(0)
        immutable(False)
    time.sleep(0.001)
sys.exit(1)
PY
  # Frames whose PNG takes some milliseconds to encode and sync: the window to catch.
  job=$(stf submit --frames 1-10 --set image.width=480 --set image.height=360 --set render.spp=1 \
        --out "$imm/f_%04d.png" --master "$ep" | sed 's/^job=//')
  caught=$(python3 "$tmp/catch.py" "$imm" 60)
  check "a temporary was caught in the immutable folder" 1 "$([ -n "$caught" ] && echo 1)"
  frame=$(sed -n 's/^f_0*\([0-9][0-9]*\)\.png\.tmp\..*/\1/p' <<<"$caught")
  wait_for 30 grep -q "job $job: write failed: frame $frame: .*attempt 2 of 4" "$tmp/master.log"
  check "its write failed, and is retried" 0 $?
  chattr -i "$imm"
  timeout 60 "$BIN/stf" wait "$job" --master "$ep" >/dev/null 2>&1
  check "once the folder can be changed again the job ends done" 0 $?
  check "with every frame written" 10 "$(find "$imm" -maxdepth 1 -name 'f_*.png' | wc -l)"
  check "and no temporary left" "" "$(find "$imm" -maxdepth 1 -name '*.tmp.*' -printf '%f\n' | xargs)"
  grep -q "$imm/f_$(printf %04d "$frame").png: removed [1-9][0-9]* temporary file(s) a failed write had to leave" "$tmp/master.log"
  check "the master says it removed the failed write's temporary" 0 $?
else
  echo "skip the immutable folder: it needs root and chattr"
fi

exit $fail
