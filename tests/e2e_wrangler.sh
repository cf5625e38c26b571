#!/usr/bin/env bash
# tests/e2e_wrangler.sh: what a render wrangler reads off a job under control (issue 23's audit).
# The one-line status says paused; a pause is reported as paused_seconds, kept across a master
# SIGKILL, and left out of the ETA; a requeue of a cancelled job renders the frames asked and no
# more, also across a restart; status lists a job's --after parents, and a submit (or --check)
# --after a cancelled job fails at once with exit 3; range errors say what is out of range.
# Every wait is bounded and every process started here is killed on exit.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
. tests/lib_e2e.sh
watchdog e2e_wrangler 300
root="$tmp/root"
mkdir -p "$root"
ep="ipc://$tmp/m.sock"
small=(--set image.width=32 --set image.height=24 --set render.spp=16)
master() {
  "$BIN/stf-master" --bind "$ep" --heartbeat-ms 200 --state "$tmp/m.db" --out-root "$root" \
    >"$tmp/$1" 2>&1 &
  master=$!
  pids+=("$master")
  wait_for 10 grep -q 'listening on' "$tmp/$1"
}
stf() { "$BIN/stf" "$1" --master "$ep" "${@:2}"; }
field() { stf status "$1" 2>/dev/null | awk -F= -v k="$2" '$1 == k {print substr($0, length(k) + 2)}'; }
row() { stf status 2>/dev/null | awk -v id="$1" '$1 == id'; }
paused_at_least() { awk -v p="$(field "$1" paused_seconds)" -v m="$2" 'BEGIN {exit !(p >= m)}'; }
done_at_least() { [ "$(field "$1" frames_done)" -ge "$2" ]; }
is_state() { [ "$(field "$1" state)" = "$2" ]; }

master m1.log
"$BIN/stf-worker" --connect "$ep" --heartbeat-ms 200 --threads 1 --name w1 >"$tmp/w.log" 2>&1 &
pids+=("$!")

# A long job, paused after two frames: the one-line table says paused, with no ETA.
a=$(stf submit --frames 1-400 "${small[@]}" --out "$root/a_%04d.exr" | sed 's/^job=//')
wait_for 60 done_at_least "$a" 2
check "the long job writes frames" 0 $?
stf pause "$a" >/dev/null
check "the one-line status shows STATE paused and ETA -" "paused -" "$(row "$a" | awk '{print $2, $6}')"
check "--json says paused" True "$(stf status "$a" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["paused"])')"
wait_for 20 paused_at_least "$a" 1.5
check "paused_seconds grows while paused" 0 $?
before=$(field "$a" paused_seconds)
kill -9 "$master"; wait "$master" 2>/dev/null
master m2.log
paused_at_least "$a" "$before"
check "after a master SIGKILL the pause counts on from where it was ($before s)" 0 $?
wait_for 20 paused_at_least "$a" 3
stf resume "$a" >/dev/null
# Two frames more than a restart may count from the disk: a worker renders again.
wait_for 60 done_at_least "$a" $(( $(field "$a" frames_done) + 2 ))
# The ETA is the rate while it ran applied to the rest: at most (elapsed - paused) / done *
# (total - done), done counting whole frames only (the master counts its tiles in flight too).
st=$(stf status "$a" --json)
read -r eta el ps fd ft <<<"$(python3 -c 'import json,sys; j=json.loads(sys.argv[1]); print(j["eta"], j["elapsed"], j["paused_seconds"], j["frames_done"], j["frames_total"])' "$st")"
awk -v e="$eta" -v el="$el" -v p="$ps" -v d="$fd" -v t="$ft" 'BEGIN {exit !(e != "None" && p >= 2.9 && e <= (el - p) / d * (t - d) + 0.5)}'
check "after resume the ETA leaves the $ps s paused out (eta $eta, elapsed $el, $fd/$ft)" 0 $?
p1=$(field "$a" paused_seconds)
sleep 0.5
check "and paused_seconds stops growing once resumed" "$p1" "$(field "$a" paused_seconds)"
stf cancel "$a" >/dev/null

# A cancelled job requeued for frames 1-2 renders those two and is done; the frames it never
# wrote stay unrendered, also when the master is killed right after the requeue.
c=$(stf submit --frames 1-400 "${small[@]}" --out "$root/c_%04d.exr" | sed 's/^job=//')
wait_for 60 done_at_least "$c" 3
stf cancel "$c" >/dev/null
wait_for 10 is_state "$c" cancelled
n=$(field "$c" frames_done)
sleep 0.3   # a frame in flight at the cancel is dropped, not written: nothing more comes
last=$(find "$root" -name 'c_*.exr' | sort | tail -1)
t1=$(stat -c %Y%N "$root/c_0001.exr" 2>/dev/null)
check "requeue of the cancelled job prints its frames" "state=queued frames=1-2" "$(stf requeue "$c" --frames 1-2 | tr '\n' ' ' | sed 's/ $//')"
kill -9 "$master"; wait "$master" 2>/dev/null
master m3.log
stf wait "$c" --timeout 60 >/dev/null 2>&1
check "it ends done" 0 $?
check "with the frames it had written and no more ($n)" "$n/$n" "$(field "$c" frames_done)/$(field "$c" frames_total)"
check "no frame past the last one it wrote before" "$last" "$(find "$root" -name 'c_*.exr' | sort | tail -1)"
check "and the last frame is not the job's last" 1 "$([ "$last" != "$root/c_0400.exr" ] && echo 1)"

# --after: the parents are listed; a submit --after a cancelled job fails at once, exit 3.
stf submit --frames 1 "${small[@]}" --after "$a,$c" --out "$root/d.exr" >"$tmp/d.out" 2>"$tmp/d.err"
check "submit --after a cancelled job exits 3" 3 $?
d=$(sed -n 's/^job=//p' "$tmp/d.out")
check "printing the job and its end, as submit --wait does" "state=failed" "$(grep '^state=' "$tmp/d.out")"
check "naming the parent" 1 "$(grep -c "job $d failed: job $a, which it runs after, was cancelled" "$tmp/d.err")"
check "the job is failed with that message" "failed job $a, which it runs after, was cancelled" "$(field "$d" state) $(field "$d" message)"
check "status lists its parents" "$a,$c" "$(field "$d" after)"
check "--json lists them as an array" "[$a, $c]" "$(stf status "$d" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["after"])')"
stf submit --frames 1 "${small[@]}" --after "$a" --out "$root/e.exr" --check >/dev/null 2>"$tmp/e.err"
check "--check --after a cancelled job: exit 3" "3 1" "$? $(grep -c "the job would fail at once: job $a, which it runs after, was cancelled" "$tmp/e.err")"
check "a job without --after has an empty list" "" "$(field "$c" after)"

# Range errors: one parser's words; a stray argument is an argument.
stf priority "$c" 99999999999 >/dev/null 2>"$tmp/p.err"
check "priority N out of range: exit 2" 2 $?
stf submit --frames 1 --priority 99999999999 --out "$root/x.exr" >/dev/null 2>"$tmp/s.err"
words="99999999999: out of range, expected an integer in -2147483648..2147483647"
check "priority and submit --priority say the same" "1 1" "$(grep -c "N $words" "$tmp/p.err") $(grep -c -- "--priority $words" "$tmp/s.err")"
stf requeue "$c" --frames 1-9999999 >/dev/null 2>"$tmp/r.err"
check "requeue --frames past the last frame says which is out of range" "2 1" \
  "$? $(grep -c -- "--frames 1-9999999: frame 9999999: out of range, expected an integer in 0..1000000" "$tmp/r.err")"
stf requeue "$c" --frames 5-3 >/dev/null 2>"$tmp/r2.err"
check "and a backwards range says so" "2 1" "$? $(grep -c -- "--frames 5-3: 5 is after 3" "$tmp/r2.err")"
stf workers extra >/dev/null 2>"$tmp/w.err"
check "workers extra: exit 2, an unexpected argument" "2 1" "$? $(grep -c "unexpected argument 'extra' (workers takes no JOB)" "$tmp/w.err")"
[ "$fail" = 0 ] && echo "e2e_wrangler: all passed"
exit "$fail"
