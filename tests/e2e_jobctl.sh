#!/usr/bin/env bash
# tests/e2e_jobctl.sh: job control as a wrangler uses it (issue 23). stf pause stops new frames
# and survives a master SIGKILL, resume starts them again; stf priority is kept; stf requeue
# renders a done job's frame again; submit --after waits for its job, fails naming it when it
# is cancelled, and keeps waiting across a restart; --on-job-end sees each end once, also one
# recorded without its hook while the master was down; --path-map rewrites the output before
# the out-root check; stf workers shows each worker's host, load and memory; the dashboard's
# pause and resume POSTs work under the POST rules. Every wait is bounded and every process
# started here is killed on exit.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
. tests/lib_e2e.sh
watchdog e2e_jobctl 300
root="$tmp/root"
mkdir -p "$root"
ep="ipc://$tmp/m.sock"
small=(--set image.width=48 --set image.height=32 --set render.spp=2)
# master LOG: a master on $tmp/m.db; its pid is in $master.
master() {
  "$BIN/stf-master" --bind "$ep" --heartbeat-ms 200 --state "$tmp/m.db" --out-root "$root" \
    --on-job-end 'echo "$STF_JOB $STF_STATE $STF_EXIT $STF_MESSAGE" >>'"$tmp/ends.txt" \
    --path-map "/their/view=$root" --http 127.0.0.1:0 >"$tmp/$1" 2>&1 &
  master=$!
  pids+=("$master")
  wait_for 10 grep -q 'listening on' "$tmp/$1"
}
stf() { "$BIN/stf" "$1" --master "$ep" "${@:2}"; }
field() { stf status "$1" 2>/dev/null | awk -F= -v k="$2" '$1 == k {print substr($0, length(k) + 2)}'; }
nframes() { find "$root" -name "$1_*.exr" | wc -l; }
ends() { grep -c "^$1 " "$tmp/ends.txt" 2>/dev/null; }
more_frames() { [ "$(nframes a)" -gt "$n2" ]; }
ended_twice() { [ "$(ends "$1")" = 2 ]; }

master m1.log
"$BIN/stf-worker" --connect "$ep" --heartbeat-ms 200 --threads 1 --name w1 >"$tmp/w.log" 2>&1 &
pids+=("$!")

# --path-map: the submitter's /their/view is the master's $root.
p=$(stf submit --frames 1 "${small[@]}" --out /their/view/p_%04d.exr | sed 's/^job=//')
stf wait "$p" --timeout 60 >/dev/null 2>&1
check "a job whose output is under a --path-map FROM ends done" 0 $?
check "its frame is written under TO" 1 "$([ -e "$root/p_0001.exr" ] && echo 1)"
check "status shows the master's path" "$root/p_%04d.exr" "$(field "$p" output)"
stf submit --frames 1 "${small[@]}" --out /their/viewer/q.exr >/dev/null 2>"$tmp/q.err"
check "a prefix that is not a whole component is not mapped: outside the root, exit 2" 2 $?

# stf workers: host, load, memory, from the worker's LOAD.
wait_for 10 sh -c "'$BIN/stf' workers --master '$ep' | grep -q '^host=$(hostname)$'"
check "stf workers shows the worker's host" 0 $?
check "and a load average" 1 "$(stf workers | grep -cE '^load=[0-9]+\.[0-9]{2} [0-9]+\.[0-9]{2} [0-9]+\.[0-9]{2}$')"
free_mb=$(stf workers | awk -F= '$1 == "mem_free_mb" {print $2}')
[ "${free_mb:-0}" -gt 0 ] 2>/dev/null
check "and its free memory ($free_mb MiB)" 0 $?

# pause, kept across a SIGKILL of the master; resume; priority.
a=$(stf submit --frames 1-1000 "${small[@]}" --set image.width=96 --set image.height=64 --set render.spp=32 --out "$root/a_%04d.exr" | sed 's/^job=//')
wait_for 60 test -e "$root/a_0002.exr"
check "the long job writes frames" 0 $?
check "stf pause prints paused=yes" "paused=yes" "$(stf pause "$a")"
check "status says paused" "yes queued" "$(field "$a" paused) $(field "$a" state)"
n1=$(nframes a); sleep 1.5; n2=$(nframes a)
check "no frame is written while paused" "$n1" "$n2"
check "stf priority prints priority=3" "priority=3" "$(stf priority "$a" 3)"
kill -9 "$master"; wait "$master" 2>/dev/null
master m2.log
check "after a restart the job is still paused, at priority 3" "yes 3" "$(field "$a" paused) $(field "$a" priority)"
sleep 1
check "and writes no frame" "$n2" "$(nframes a)"
check "stf resume prints paused=no" "paused=no" "$(stf resume "$a")"
wait_for 30 more_frames
check "after resume frames come again" 0 $?
check "pause of an unknown job: exit 6" 6 "$(stf pause 999 >/dev/null 2>&1; echo $?)"

# The dashboard's buttons: a POST with the page's header pauses and resumes; one without is refused.
port=$(grep -o 'dashboard on http://[^ ]*' "$tmp/m2.log" | sed 's|.*:\([0-9]*\)/$|\1|')
url="http://127.0.0.1:$port"
check "POST /api/jobs/A/pause from the page" '{"job":'"$a"',"paused":true}' \
  "$(curl -s -m 10 -X POST -H 'X-STF-Request: 1' "$url/api/jobs/$a/pause")"
check "the job reads paused" yes "$(field "$a" paused)"
check "a POST without the page's header is refused" 403 \
  "$(curl -s -m 10 -o /dev/null -w '%{http_code}' -X POST "$url/api/jobs/$a/resume")"
check "POST /api/jobs/A/resume from the page" '{"job":'"$a"',"paused":false}' \
  "$(curl -s -m 10 -X POST -H 'X-STF-Request: 1' "$url/api/jobs/$a/resume")"
check "POST /api/jobs/A/priority?value=9" '{"job":'"$a"',"priority":9}' \
  "$(curl -s -m 10 -X POST -H 'X-STF-Request: 1' "$url/api/jobs/$a/priority?value=9")"
check "status --json has the priority and the pause flag" "9 False" "$(stf status "$a" --json | python3 -c 'import json,sys; j=json.load(sys.stdin); print(j["priority"], j["paused"])')"

# --after: waits for its job, through a restart; fails naming it when it is cancelled.
d=$(stf submit --frames 1 "${small[@]}" --after "$a" --out "$root/d.exr" | sed 's/^job=//')
check "a job --after a running one waits" "queued waiting for job $a" "$(field "$d" state) $(field "$d" message)"
kill -9 "$master"; wait "$master" 2>/dev/null
master m3.log
check "and still waits after a restart" "queued waiting for job $a" "$(field "$d" state) $(field "$d" message)"
stf cancel "$a" >/dev/null
stf wait "$d" --timeout 30 >/dev/null 2>&1
check "once that job is cancelled, wait on the dependent exits 3" 3 $?
check "its message names the job" "job $a, which it runs after, was cancelled" "$(field "$d" message)"
e=$(stf submit --frames 1 "${small[@]}" --after "$p" --out "$root/e.exr" | sed 's/^job=//')
stf wait "$e" --timeout 60 >/dev/null 2>&1
check "a job --after a done one runs" 0 $?
check "--after an unknown job: exit 2" 2 "$(stf submit --frames 1 --after 999 --out "$root/x.exr" >/dev/null 2>&1; echo $?)"

# requeue: frame 1 of the done job p again.
before=$(stat -c %Y.%y "$root/p_0001.exr")
check "stf requeue of a done job" "state=queued frames=1-1" "$(stf requeue "$p" --frames 1-1 | tr '\n' ' ' | sed 's/ $//')"
stf wait "$p" --timeout 60 >/dev/null 2>&1
check "it ends done again" 0 $?
[ "$(stat -c %Y.%y "$root/p_0001.exr")" != "$before" ]
check "its frame is written again" 0 $?
check "requeue outside the job's frames: exit 2" 2 "$(stf requeue "$p" --frames 5-6 >/dev/null 2>&1; echo $?)"
check "the log says requeued" 1 "$(stf logs "$p" | grep -c ' requeued frames 1-1$')"
# A job of a frame list: a requeue of only frames its list leaves out is no work, refused (it
# once queued a job with nothing to render, which stayed running for ever); one that holds a
# listed frame renders that frame.
l=$(stf submit --frames 1-7x3 "${small[@]}" --out "$root/l_%d.exr" --wait | sed -n 's/^job=//p')
stf requeue "$l" --frames 2-3 >"$root/lr.out" 2>&1
check "requeue of frames the job's list leaves out: exit 2, saying so" "2 1" \
  "$? $(grep -c "frames 2-3 hold none of job $l's frames (1-7x3)" "$root/lr.out")"
check "and the job stays done" done "$(field "$l" state)"
check "requeue of 2-4 renders frame 4 again and ends" "0 0" \
  "$(stf requeue "$l" --frames 2-4 >/dev/null; echo $?) $(stf wait "$l" --timeout 60 >/dev/null 2>&1; echo $?)"
url3="http://127.0.0.1:$(grep -o 'dashboard on http://[^ ]*' "$tmp/m3.log" | sed 's|.*:\([0-9]*\)/$|\1|')"
check "POST /api/jobs/L/requeue?frames=2-3: 400, saying why as stf does" \
  '{"error":"cannot requeue job '"$l"': frames 2-3 hold none of job '"$l"''"'"'s frames (1-7x3)"} 400' \
  "$(curl -s -m 10 -w ' %{http_code}' -X POST -H 'X-STF-Request: 1' "$url3/api/jobs/$l/requeue?frames=2-3" | tr -d '\n')"
check "POST /api/jobs/L/requeue?frames=7" '{"job":'"$l"',"state":"queued","frames":"7-7"}' \
  "$(curl -s -m 10 -X POST -H 'X-STF-Request: 1' "$url3/api/jobs/$l/requeue?frames=7")"
stf wait "$l" --timeout 60 >/dev/null 2>&1
check "and it ends done" 0 $?

# A job that ended refuses the commands that need a live one: exit 1, in English, over HTTP too.
refused() {  # refused CMD ARGS...: the exit code and the message of a refused command
  stf "$@" >/dev/null 2>"$tmp/refused.err"
  echo "$? $(cat "$tmp/refused.err")"
}
check "pause of a done job" "1 stf: error: cannot pause job $p: it is already done" \
  "$(refused pause "$p")"
check "resume of a cancelled job" "1 stf: error: cannot resume job $a: it is already cancelled" \
  "$(refused resume "$a")"
check "priority of a failed job" \
  "1 stf: error: cannot change the priority of job $d: it has already failed" \
  "$(refused priority "$d" 3)"
check "cancel of a done job" "1 stf: error: cannot cancel job $p: it is already done" \
  "$(refused cancel "$p")"
check "requeue outside the job's frames" \
  "2 stf: error: cannot requeue job $p: frames 5-6 are not within job $p's 1-1" \
  "$(refused requeue "$p" --frames 5-6)"
printf 'v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nf 1 2 3 4\n' >"$tmp/quad.obj"
q=$(stf submit --frames 1 "${small[@]}" --set "mesh.file=$tmp/quad.obj" --out "$root/m.exr" \
  --wait | sed -n 's/^job=//p')
check "requeue of an ended job with a mesh says why" \
  "1 stf: error: cannot requeue job $q: its meshes were let go when it ended; submit it again" \
  "$(refused requeue "$q")"
check "POST /api/jobs/P/priority of a done job: 409, worded as stf" \
  '{"error":"cannot change the priority of job '"$p"': it is already done"} 409' \
  "$(curl -s -m 10 -w ' %{http_code}' -X POST -H 'X-STF-Request: 1' "$url3/api/jobs/$p/priority?value=2" | tr -d '\n')"
check "POST /api/jobs/A/pause of a cancelled job: 409" \
  '{"error":"cannot pause job '"$a"': it is already cancelled"} 409' \
  "$(curl -s -m 10 -w ' %{http_code}' -X POST -H 'X-STF-Request: 1' "$url3/api/jobs/$a/pause" | tr -d '\n')"

# --on-job-end: each end once, with the state and stf wait's code.
wait_for 10 ended_twice "$p"
check "the hook saw p done twice (once per end)" "2 $p done 0" "$(ends "$p") $(grep "^$p " "$tmp/ends.txt" | sed 's/ *$//' | sort -u)"
check "the hook saw a cancelled once, exit 4" "1 $a cancelled 4 cancelled" "$(ends "$a") $(grep "^$a " "$tmp/ends.txt")"
check "the hook saw d failed, exit 3, with its message" "$d failed 3 job $a, which it runs after, was cancelled" "$(grep "^$d " "$tmp/ends.txt")"
# An end recorded without its hook (a master killed between the two) gets it at the next start.
kill -9 "$master"; wait "$master" 2>/dev/null
sqlite3 "$tmp/m.db" "UPDATE jobs SET hook_ran = 0 WHERE id = $e"
master m4.log
wait_for 10 ended_twice "$e"
check "the restart runs the hook of the job whose end had none" 2 "$(ends "$e")"
check "and no other hook again" "2 1" "$(ends "$p") $(ends "$a")"
[ "$fail" = 0 ] && echo "e2e_jobctl: all passed"
exit "$fail"
