#!/usr/bin/env bash
# tests/e2e_http_guard.sh: what the dashboard refuses, and what it survives. Without a token a
# request whose Host is not the master's own address (DNS rebinding) is 421; a POST without
# X-STF-Request, with a foreign Origin, or with a cross-site Sec-Fetch-Site is 403 and cancels
# nothing; a body is refused (413, or 401 first with a token) before it is read; 70 half-open
# connections leave the dashboard and the main loop answering; one address gets at most 128
# connections. Headless Chromium shows a hostile worker name and output path as text, not
# markup. Every wait is bounded; every process is killed on exit.
set -u
cd "$(dirname "$0")/.." || exit 1
top=$(pwd)
BIN=$top/bin
for c in curl chromium python3; do
  command -v $c >/dev/null || { echo "e2e_http_guard: $c is not installed (make deps)"; exit 1; }
done
. tests/lib_e2e.sh
watchdog e2e_http_guard 180
ep="ipc://$tmp/m.sock"
"$BIN/stf-master" --bind "$ep" --state "$tmp/m.db" --out-root "$tmp" --heartbeat-ms 200 --http 127.0.0.1:0 >"$tmp/m.log" 2>&1 &
pids+=("$!")
wait_for 5 grep -q 'dashboard on http://' "$tmp/m.log" || { echo "FAIL: no dashboard"; cat "$tmp/m.log"; exit 1; }
port=$(grep -o 'dashboard on http://[^ ]*' "$tmp/m.log" | sed 's|.*:\([0-9]*\)/$|\1|')
url="http://127.0.0.1:$port"
stf() { timeout 60 "$BIN/stf" "$@" --master "$ep"; }
code() { curl -s -m 10 -o "$tmp/body" -w '%{http_code}' "$@"; }
state() { stf status "$1" | sed -n 's/^state=//p'; }
# A worker named as markup that would set the page's title if it ran.
evil='<img src=x onerror="document.title=1">'
"$BIN/stf-worker" --connect "$ep" --heartbeat-ms 200 --name "w$evil" --threads 1 >"$tmp/w.log" 2>&1 &
pids+=("$!")
mkdir -p "$tmp/$evil"
stf submit --frames 1-100000 --set image.width=16 --set image.height=16 --set render.spp=1 \
  --out "$tmp/$evil/f_%06d.png" >/dev/null
check "a long job is submitted" running "$(wait_for 10 sh -c "$BIN/stf status 1 --master $ep | grep -q state=running"; state 1)"

# --- Host (DNS rebinding) ---------------------------------------------------------------------------
for h in attacker.example "attacker.example:$port" "127.0.0.1:$((port + 1))" "localhost.attacker.example:$port" ""; do
  check "GET /api/jobs with Host '$h' is 421" 421 "$(code -H "Host: $h" "$url/api/jobs")"
done
check "and the page with a foreign Host too" 421 "$(code -H 'Host: attacker.example' "$url/")"
for h in "127.0.0.1:$port" "localhost:$port" "LocalHost:$port" "[::1]:$port"; do
  check "GET /api/jobs with Host $h is 200" 200 "$(code -H "Host: $h" "$url/api/jobs")"
done

# --- cross-site POSTs --------------------------------------------------------------------------------
cancel="$url/api/jobs/1/cancel"
check "the review's cross-site POST (Origin evil, text/plain body) is refused" 413 \
  "$(code -X POST -H 'Origin: http://evil.example' -H 'Sec-Fetch-Site: cross-site' -H 'Content-Type: text/plain' --data x "$cancel")"
check "a POST without X-STF-Request is 403" 403 "$(code -X POST "$cancel")"
check "and says what it needs" 1 "$(grep -c 'X-STF-Request: 1' "$tmp/body")"
check "X-STF-Request: 0 is 403" 403 "$(code -X POST -H 'X-STF-Request: 0' "$cancel")"
check "a foreign Origin is 403, even with the header" 403 "$(code -X POST -H 'X-STF-Request: 1' -H 'Origin: http://evil.example' "$cancel")"
check "Origin null is 403" 403 "$(code -X POST -H 'X-STF-Request: 1' -H 'Origin: null' "$cancel")"
check "Origin of another port is 403" 403 "$(code -X POST -H 'X-STF-Request: 1' -H "Origin: http://127.0.0.1:$((port + 1))" "$cancel")"
for site in cross-site same-site; do
  check "Sec-Fetch-Site: $site is 403, even with the header" 403 "$(code -X POST -H 'X-STF-Request: 1' -H "Sec-Fetch-Site: $site" "$cancel")"
done
check "after all that the job still runs" running "$(state 1)"

# --- bodies ---------------------------------------------------------------------------------------------
check "a GET with a body is 413" 413 "$(code -X GET --data hello "$url/api/jobs")"
check "a chunked POST is 413" 413 "$(code -X POST -H 'X-STF-Request: 1' -H 'Transfer-Encoding: chunked' --data x "$cancel")"
head -c 20000000 /dev/zero >"$tmp/big"
# A client that asks first (Expect: 100-continue, curl's default for a large body) gets the 413
# before it sends a byte of the body.
r=$(curl -s -m 20 -o /dev/null --expect100-timeout 15 -w '%{http_code} %{size_upload}' -X POST \
  --data-binary @"$tmp/big" "$url/nope")
check "a 20 MB POST that asks first is 413 with no byte of its body sent" "413 0" "$r"
# One that sends at once is cut off: the master answers 413 and closes before the body is in,
# so the client either reads the 413 or, under load, has its upload reset by the close; either
# way well short of 20 MB.
r=$(curl -s -m 20 -o /dev/null -H 'Expect:' -w '%{http_code} %{size_upload}' -X POST --data-binary @"$tmp/big" "$url/nope")
case ${r% *} in 413|000) c=ok ;; *) c=${r% *} ;; esac
check "a 20 MB POST sent at once is refused before its body is read (${r% *}, sent: ${r#* } bytes)" "ok 1" \
  "$c $([ "${r#* }" -lt 20000000 ] && echo 1)"
check "still running" running "$(state 1)"

# --- a same-origin POST, as the page's apiPost sends it --------------------------------------------------
check "POST with X-STF-Request: 1, Origin and Sec-Fetch-Site same-origin is 200" 200 \
  "$(code -X POST -H 'X-STF-Request: 1' -H "Origin: http://127.0.0.1:$port" -H 'Sec-Fetch-Site: same-origin' -H 'Content-Length: 0' "$cancel")"
check "and cancels" cancelled "$(state 1)"

# --- held connections ---------------------------------------------------------------------------------------
stf submit --frames 1-100000 --set image.width=16 --set image.height=16 --set render.spp=1 \
  --out "$tmp/$evil/g_%06d.png" >/dev/null
# hold N EXPECT OUT: N connections that send half a request and keep it open; once all are
# connected, "N CLOSED" goes to OUT, CLOSED being how many the server closed: waited for until
# EXPECT are (at most 20 s), then 1 s more for any beyond.
cat >"$tmp/hold.py" <<'PY'
import socket, sys, time, select
port, n, expect, out = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
socks = []
for _ in range(n):
    s = socket.create_connection(("127.0.0.1", port), timeout=5)
    s.sendall(b"GET / HTTP/1.1\r\nHost: 127.0.0.1:%d\r\nX-a: " % port)
    socks.append(s)
closed, start, settle = set(), time.time(), None
while time.time() < start + 20 and (settle is None or time.time() < settle):
    if settle is None and len(closed) >= expect: settle = time.time() + 1
    r, _, _ = select.select([s for s in socks if s not in closed], [], [], 0.1)
    for s in r:
        try:
            gone = s.recv(1) == b""
        except OSError:         # reset
            gone = True
        if gone: closed.add(s)
open(out, "w").write("%d %d\n" % (n, len(closed)))
time.sleep(60)
PY
python3 "$tmp/hold.py" "$port" 70 0 "$tmp/held.70" &
hold=$!
pids+=("$hold")
wait_for 30 test -s "$tmp/held.70"
check "70 half-open connections are held, none closed" "70 0" "$(cat "$tmp/held.70")"
t0=$(date +%s%N)
check "with them open, GET /api/jobs answers within 2 s" 200 "$(curl -s -m 2 -o /dev/null -w '%{http_code}' "$url/api/jobs")"
check "and the page" 200 "$(curl -s -m 2 -o /dev/null -w '%{http_code}' "$url/")"
check "and the main loop answers stf status" running "$(timeout 2 "$BIN/stf" status 2 --master "$ep" | sed -n 's/^state=//p')"
echo "     (three answers in $(( ($(date +%s%N) - t0) / 1000000 )) ms)"
kill "$hold"; wait "$hold" 2>/dev/null
python3 "$tmp/hold.py" "$port" 140 12 "$tmp/held.140" &
hold=$!
pids+=("$hold")
wait_for 30 test -s "$tmp/held.140"
read -r n140 closed140 <"$tmp/held.140"
# 12 exactly, unless some of the 70 before were not yet seen closed by the server.
check "of 140 connections from one address, the 12 past 128 are closed ($closed140)" 1 \
  "$([ "$n140" = 140 ] && [ "$closed140" -ge 12 ] && [ "$closed140" -le 20 ] && echo 1)"
kill "$hold"; wait "$hold" 2>/dev/null

# --- headless Chromium: hostile names are text -------------------------------------------------------------
profile=$(mktemp -d "$tmp/chrome.XXXXXX")
timeout 60 chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
  --disable-background-networking --disable-component-update --disable-sync \
  --user-data-dir="$profile" --virtual-time-budget=5000 --dump-dom "$url/" >"$tmp/dom.html" 2>>"$tmp/chrome.err"
check "chromium --dump-dom exits 0" 0 $?
python3 - "$tmp/dom.html" "$evil" <<'PY'
import html, re, sys
d, evil = open(sys.argv[1]).read(), sys.argv[2]
assert "updated" in d, "the page's script did not run"
assert "<title>spacetime-farm</title>" in d, "the page's title changed: markup ran"
assert not re.search(r'<img src="x"', d), "the hostile name became an element"
m = re.search(r'<tr data-worker="(.*?)">(.*?)</tr>', d, re.S)
assert m and html.unescape(m.group(1)) == "w" + evil, m and m.group(1)
cells = re.findall(r'<td[^>]*>(.*?)</td>', m.group(2), re.S)
assert html.unescape(cells[0]) == "w" + evil and "&lt;img" in cells[0], cells[0]
jobs = re.findall(r'<tr data-job="\d+">(.*?)</tr>', d, re.S)
heads = re.findall(r'<th>(.*?)</th>', re.search(r'<table id="jobs">(.*?)</thead>', d, re.S).group(1))
col = heads.index("output")                     # the column, wherever the table puts it
outs = [re.findall(r'<td[^>]*>(.*?)</td>', j, re.S)[col] for j in jobs]
assert len(outs) == 2 and all(evil in html.unescape(o) and "&lt;img" in o for o in outs), outs
PY
check "the worker's name and the jobs' outputs are in the DOM as text, and no markup ran" 0 $?

[ $fail = 0 ] && echo "e2e_http_guard: all passed" || { echo "e2e_http_guard: FAILED; logs:"; tail -n 20 "$tmp"/*.log; }
exit $fail
