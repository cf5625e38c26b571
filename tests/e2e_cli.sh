#!/usr/bin/env bash
# tests/e2e_cli.sh: the command line as a script sees it, against a real master and worker on
# ipc:// in a temporary folder: endpoints refused before any bind or connect (exit 2), --json
# errors as one object on stdout (each output checked by python3 -m json.tool), one wording for
# an unknown job, stf status's times, range, scene and filters, and --skip-existing in one
# process and on the farm (only the missing frames are written; the others keep their mtime,
# to the nanosecond, and their inode); frame lists and steps (1-9x4, 7,3,5-6) in stf render,
# particles and on the farm.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
for p in stf stf-master stf-worker; do
  [ -x "$BIN/$p" ] || { echo "e2e_cli: $BIN/$p not built"; exit 1; }
done
. tests/lib_e2e.sh

json_ok() { python3 -m json.tool "$1" >/dev/null 2>&1; }  # json_ok FILE: one JSON document
# field FILE KEY: a key=value value
field() { awk -v k="$2=" 'index($0, k) == 1 {print substr($0, length(k) + 1); exit}' "$1"; }

# -- endpoints: refused before anything binds or connects
timeout 10 "$BIN/stf-master" --bind tcp://127.0.0.1:80x --state :memory: 2>"$tmp/e.err"
check "master: --bind tcp://127.0.0.1:80x exits 2" 2 $?
grep -q "endpoint 'tcp://127.0.0.1:80x': the port must be a whole number 1..65535" "$tmp/e.err"
check "master: the bad port is named" 0 $?
timeout 10 "$BIN/stf-worker" --connect tcp://127.0.0.1:65536 2>"$tmp/e.err"
check "worker: --connect port 65536 exits 2" 2 $?
timeout 10 "$BIN/stf" status --master tcp://127.0.0.1 2>"$tmp/e.err"
check "client: --master without a port exits 2" 2 $?
grep -q "no port" "$tmp/e.err"
check "client: says the port is missing" 0 $?
STF_MASTER=udp://x:1 timeout 10 "$BIN/stf" workers --json >"$tmp/e.json" 2>"$tmp/e.err"
check "client: a bad \$STF_MASTER exits 2" 2 $?
grep -q '^stf: error: \$STF_MASTER: endpoint' "$tmp/e.err"
check "client: blames \$STF_MASTER" 0 $?
json_ok "$tmp/e.json" && grep -q '"exit": *2' "$tmp/e.json"
check "client: --json error document with exit 2" 0 $?

timeout 10 "$BIN/stf" status 1 --last 2 --master "ipc://$tmp/nobody.sock" --timeout 5 2>"$tmp/e.err"
check "client: status JOB --last is a usage error, found before asking any master (exit 2)" 2 $?

# -- a farm: one master, one worker
ep="ipc://$tmp/m.sock"
"$BIN/stf-master" --bind "$ep" --state :memory: --out-root / --heartbeat-ms 200 >"$tmp/master.log" 2>&1 &
pids+=("$!")
"$BIN/stf-worker" --connect "$ep" --heartbeat-ms 200 --name w1 >"$tmp/w1.log" 2>&1 &
pids+=("$!")
stf() { timeout 30 "$BIN/stf" "$@" --master "$ep"; }
up=0
for _ in $(seq 100); do
  stf workers --timeout 0.5 2>/dev/null | grep -q '^name=w1' && { up=1; break; }
  sleep 0.1
done
check "farm: the worker joined" 1 $up
# A second master on the ipc:// path in use is refused (libzmq's bind would remove the first's
# socket file and take the path over), and the first still answers.
timeout 10 "$BIN/stf-master" --bind "$ep" --state :memory: --out-root / 2>"$tmp/m2.err"
check "a second master on the same ipc path: exit 1, address in use" "1 1" \
  "$? $(grep -c "bind $ep: Address already in use (another process listens on it)" "$tmp/m2.err")"
check "and the first master still answers" 0 "$(stf workers --timeout 2 >/dev/null 2>&1; echo $?)"

# an empty list says so
stf status >"$tmp/s.out" 2>"$tmp/s.err"
check "status: no jobs exits 0" 0 $?
check "status: no jobs prints nothing on stdout" "" "$(cat "$tmp/s.out")"
grep -q "^stf: no jobs on $ep" "$tmp/s.err"
check "status: no jobs says so" 0 $?
stf status --json >"$tmp/s.json"
check "status --json: no jobs is []" "[]" "$(cat "$tmp/s.json")"

# submit --wait --json: one document
small=(--set image.width=24 --set image.height=16 --set render.spp=2)
stf submit --frames 2-3 "${small[@]}" --out "$tmp/a_%d.png" --wait --json >"$tmp/w.json" 2>"$tmp/w.err"
check "submit --wait --json: exit 0" 0 $?
json_ok "$tmp/w.json"
check "submit --wait --json: one JSON document" 0 $?
python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); sys.exit(0 if d["state"]=="done" and d["exit"]==0 and d["job"]==1 else 1)' "$tmp/w.json"
check "submit --wait --json: job, state and exit in it" 0 $?

# status of an ended job: start, end, elapsed, frame range, scene name
stf status 1 >"$tmp/s1.out"
check "status 1: frames" "2-3" "$(field "$tmp/s1.out" frames)"
check "status 1: scene" "teepee" "$(field "$tmp/s1.out" scene)"
for k in submitted started ended; do
  [[ $(field "$tmp/s1.out" $k) =~ ^[0-9]{4}-[0-9]{2}-[0-9]{2}T[0-9:]{8}(\.[0-9]{3})?Z$ ]]
  check "status 1: $k is a UTC time" 0 $?
done
[[ $(field "$tmp/s1.out" elapsed) =~ ^[0-9]+\.[0-9]$ ]]
check "status 1: elapsed in seconds" 0 $?
stf status 1 --json >"$tmp/s1.json"
python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); sys.exit(0 if d["first"]==2 and d["last"]==3 and d["scene"]=="teepee" and d["elapsed"]>=0 and d["ended"]>=d["started"] else 1)' "$tmp/s1.json"
check "status 1 --json: range, scene, times" 0 $?

# a long job to cancel, a failed one, then the filters
stf submit --frames 1-48 --out "$tmp/long_%d.png" >/dev/null  # the default 320x240: seconds
stf wait 2 --timeout 0.5 --json >"$tmp/w2.json" 2>"$tmp/w2.err"
check "wait --timeout: exit 7 (the master answers; the job runs on)" 7 $?
json_ok "$tmp/w2.json" && grep -q '"error": "job 2 did not end within 0.5s"' <(python3 -m json.tool "$tmp/w2.json")
check "wait --timeout --json: the error as a document" 0 $?
stf status --state running --long >"$tmp/r.out"
check "status --state running: job 2 only" "2" "$(grep '^id=' "$tmp/r.out" | cut -d= -f2 | tr '\n' ' ' | xargs)"
stf cancel 2 >/dev/null
stf cancel 2 --json >"$tmp/c.json" 2>"$tmp/c.err"
check "cancel of an ended job: exit 1" 1 $?
check "cancel of a cancelled job says so" "stf: error: cannot cancel job 2: it is already cancelled" \
  "$(cat "$tmp/c.err")"
stf cancel 1 2>"$tmp/c1.err"
check "cancel of a done job says so" "stf: error: cannot cancel job 1: it is already done" \
  "$(cat "$tmp/c1.err")"
json_ok "$tmp/c.json" && grep -q '"exit": 1' <(python3 -m json.tool "$tmp/c.json")
check "cancel of an ended job --json: error document" 0 $?
stf submit --frames 1 "${small[@]}" --set scene.name=three --out "$tmp/b_%d.png" --wait >/dev/null
stf status --state ended --long >"$tmp/e.out"
check "status --state ended: jobs 1 2 3" "1 2 3" "$(grep '^id=' "$tmp/e.out" | cut -d= -f2 | xargs)"
stf status --state cancelled --json >"$tmp/cx.json"
python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); sys.exit(0 if [j["id"] for j in d]==[2] else 1)' "$tmp/cx.json"
check "status --state cancelled --json: job 2" 0 $?
stf status --last 2 --long >"$tmp/l.out"
check "status --last 2: jobs 2 3" "2 3" "$(grep '^id=' "$tmp/l.out" | cut -d= -f2 | xargs)"
stf status --state failed 2>"$tmp/f.err"
check "status --state failed: exit 0" 0 $?
grep -q "^stf: no failed jobs on" "$tmp/f.err"
check "status --state failed: says there are none" 0 $?
stf status --state bogus 2>/dev/null
check "status --state bogus: exit 2" 2 $?
# without JOB: one line a job under a header, the message last
stf status >"$tmp/t.out"
check "status: a header and one line a job" 4 "$(wc -l <"$tmp/t.out")"
check "status: the header" "ID STATE PRI FRAMES DONE ETA ELAPSED SCENE SUBMITTED MESSAGE" \
  "$(head -1 "$tmp/t.out" | xargs)"
check "status: job 3's line" "3 done 0 1 1/1 - three" \
  "$(awk '$1 == 3 {print $1, $2, $3, $4, $5, $6, $8}' "$tmp/t.out")"
check "status: job 2's line ends with its message" "cancelled" "$(awk '$1 == 2 {print $NF}' "$tmp/t.out")"
[[ $(awk '$1 == 1 {print $7, $9}' "$tmp/t.out") =~ ^[0-9]+:[0-9]{2}:[0-9]{2}\ [0-9]{4}-[0-9]{2}-[0-9]{2}T[0-9:]{8}Z$ ]]
check "status: elapsed as H:MM:SS, submitted as a UTC time" 0 $?
check "status --long: key=value lines" 3 "$(stf status --long | grep -c '^id=')"
stf status --lon 2>"$tmp/dym.err"
check "status --lon: exit 2" 2 $?
grep -q "unknown option '--lon' (did you mean --long?)" "$tmp/dym.err"
check "status --lon: did you mean --long" 0 $?

# one wording for an unknown job, and --json errors everywhere
for c in status wait cancel logs; do
  stf $c 99 --json >"$tmp/u.json" 2>"$tmp/u.err"
  check "$c 99: exit 6" 6 $?
  check "$c 99: the message" "stf: error: unknown job 99" "$(cat "$tmp/u.err")"
  json_ok "$tmp/u.json" && python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); sys.exit(0 if d=={"job":99,"error":"unknown job 99","exit":6} else 1)' "$tmp/u.json"
  check "$c 99 --json: {job, error, exit}" 0 $?
done
stf status --bogus --json >"$tmp/b.json" 2>/dev/null
check "status --bogus --json: exit 2" 2 $?
json_ok "$tmp/b.json"
check "status --bogus --json: a document" 0 $?
stf submit --frames 1 --out /proc/x_%d.png --json >"$tmp/p.json" 2>"$tmp/p.err"
check "submit to /proc: refused before the job, exit 2" 2 $?
grep -q "/proc/x_1.png: cannot write" "$tmp/p.json"
check "submit to /proc --json: the reason in the document" 0 $?

# -- --skip-existing: one process, then the farm
out="$tmp/sk_%d.exr"
timeout 60 "$BIN/stf" render --frames 1-4 "${small[@]}" --out "$out" --quiet
check "render 1-4: written" 4 "$(ls "$tmp"/sk_*.exr | wc -l)"
rm "$tmp/sk_2.exr" "$tmp/sk_4.exr"
before=$(stat -c "%n %.9Y %i" "$tmp/sk_1.exr" "$tmp/sk_3.exr" | md5sum)
m1=$(stat -c %y "$tmp/sk_1.exr")
sleep 1.1
timeout 60 "$BIN/stf" render --frames 1-4 "${small[@]}" --out "$out" --skip-existing 2>"$tmp/sk.err"
check "render --skip-existing: exit 0" 0 $?
check "render --skip-existing: frames 1 and 3 skipped" 2 "$(grep -c 'skipped' "$tmp/sk.err")"
check "render --skip-existing: frames 2 and 4 rendered" 2 "$(grep -c -- '-> .*sk_[24].exr' "$tmp/sk.err")"
check "render --skip-existing: all four there" 4 "$(ls "$tmp"/sk_*.exr | wc -l)"
check "render --skip-existing: the others keep their mtime" "$before" \
  "$(stat -c "%n %.9Y %i" "$tmp/sk_1.exr" "$tmp/sk_3.exr" | md5sum)"
# the same frames of another scene (another spp) are not this job's
timeout 60 "$BIN/stf" render --frames 1-4 "${small[@]}" --set render.spp=3 --out "$out" --skip-existing 2>"$tmp/sk2.err"
check "render --skip-existing, other spp: nothing skipped" 0 "$(grep -c 'skipped' "$tmp/sk2.err")"
[ "$(stat -c %y "$tmp/sk_1.exr")" != "$m1" ]
check "render --skip-existing, other spp: frame 1 rewritten" 0 $?
# the farm, on files the farm wrote: job 1's frames 2-3 of a_%d.png, plus frame 4 missing
m2=$(stat -c "%n %.9Y %i" "$tmp/a_2.png" "$tmp/a_3.png" | md5sum)
stf submit --frames 2-4 "${small[@]}" --out "$tmp/a_%d.png" --skip-existing --wait >"$tmp/fs.out" 2>&1
check "submit --skip-existing: done" "state=done" "$(grep '^state=' "$tmp/fs.out")"
check "submit --skip-existing: frame 4 written" 1 "$(ls "$tmp"/a_4.png 2>/dev/null | wc -l)"
check "submit --skip-existing: frames 2 and 3 keep their mtime" "$m2" \
  "$(stat -c "%n %.9Y %i" "$tmp/a_2.png" "$tmp/a_3.png" | md5sum)"
check "submit --skip-existing: the master logged two skips" 2 "$(grep -c 'skipped' "$tmp/master.log")"
job=$(grep -c '^id=' <(stf status --long))
check "submit --skip-existing: status counts the skipped frames as done" "3" \
  "$(stf status "$job" | awk -F= '$1 == "frames_done" {print $2}')"

# -- frame lists and steps: one process, and the farm (the list goes to the master with the job)
timeout 60 "$BIN/stf" render --frames 1-9x4 "${small[@]}" --out "$tmp/fl_%d.exr" --quiet 2>"$tmp/fl.err"; rc=$?; [ $rc = 0 ] || cat "$tmp/fl.err"
check "render --frames 1-9x4: exit 0" 0 $rc
check "render --frames 1-9x4: frames 1 5 9, no other" "fl_1.exr fl_5.exr fl_9.exr" \
  "$(cd "$tmp" && ls fl_*.exr | sort -V | xargs)"
timeout 60 "$BIN/stf" render --frames 5 "${small[@]}" --out "$tmp/one_%d.exr" --quiet
idiff -fail 0 -failpercent 0 -warn 0 "$tmp/fl_5.exr" "$tmp/one_5.exr" >/dev/null 2>&1
check "render: frame 5 of a stepped list has the bits of frame 5 alone" 0 $?
timeout 60 "$BIN/stf" particles --frames 2,4 "${small[@]}" --out "$tmp/pl_%d.csv"
check "particles --frames 2,4: those two" "pl_2.csv pl_4.csv" "$(cd "$tmp" && ls pl_*.csv | xargs)"
stf submit --frames 7,3,5-6 "${small[@]}" --out "$tmp/fj_%d.exr" --wait >"$tmp/fj.out" 2>&1
check "submit --frames 7,3,5-6 --wait: done" "state=done" "$(grep '^state=' "$tmp/fj.out")"
check "the farm wrote frames 3 5 6 7 only" "fj_3.exr fj_5.exr fj_6.exr fj_7.exr" \
  "$(cd "$tmp" && ls fj_*.exr | sort -V | xargs)"
job=$(sed -n 's/^job=//p' "$tmp/fj.out")
stf status "$job" >"$tmp/fj.st"
check "its status: frames 3-7, 4 of 4 done" "3-7 4 4" \
  "$(field "$tmp/fj.st" frames) $(field "$tmp/fj.st" frames_done) $(field "$tmp/fj.st" frames_total)"
check "its log names the list" 1 "$(stf logs "$job" | grep -c 'submitted frames 7,3,5-6 -> ')"
timeout 10 "$BIN/stf" render --frames 1-9x0 --out "$tmp/bad_%d.exr" 2>"$tmp/fl.err"
check "render --frames 1-9x0: exit 2, saying what a list is" "2 1" \
  "$? $(grep -c -- '--frames 1-9x0: expected N, A-B, A-BxS' "$tmp/fl.err")"
# stf render --progress names the frame being rendered (writing runs a frame behind), and ends
# on the last one's 100 %.
timeout 30 "$BIN/stf" render --frames 1-3 "${small[@]}" --out "$tmp/pg_%d.exr" --progress --quiet \
  2>"$tmp/pg.err"
check "render --progress shows frames 1, 2 and 3 of 3, and ends at frame 3's 100 %" "0 1 2 3 3 100.0%" \
  "$? $(tr '\r' '\n' <"$tmp/pg.err" | grep -o 'frame [0-9] of 3' | uniq | cut -d' ' -f2 | xargs) \
$(tr '\r' '\n' <"$tmp/pg.err" | grep 'of tiles' | tail -1 | awk '{print $2, $5}')"

# "%%" is a literal '%', not a frame number: several frames into one file are refused, by
# stf render and by a submit, before anything is rendered.
timeout 10 "$BIN/stf" render --frames 1-2 "${small[@]}" --out "$tmp/pc%%d.png" 2>"$tmp/pc.err"
check "render --frames 1-2 --out pc%%d.png: exit 2, no frame number" "2 1 0" \
  "$? $(grep -c 'has no frame number but 2 frames were asked' "$tmp/pc.err") $(ls "$tmp" | grep -c '^pc%')"
timeout 10 "$BIN/stf" submit --frames 1-3 "${small[@]}" --out "$tmp/ps%%d.png" --wait >"$tmp/ps.out" 2>&1
check "submit --frames 1-3 --out ps%%d.png: exit 2, no frame number" "2 1" \
  "$? $(grep -c 'has no frame number but 3 frames were asked' "$tmp/ps.out")"

[ $fail = 0 ] && echo "e2e_cli: all passed"
exit $fail
