#!/usr/bin/env bash
# tests/e2e_http.sh: the master's dashboard and JSON API (--http) on a real farm (master + worker
# on ipc://, HTTP on a free loopback port): the API gives byte for byte what stf status, workers
# and logs --json print; latest.png is the job's newest frame as the .png writer writes it; POST
# cancel works and nothing else writes; unknown ids, other methods and path traversal get 404 or
# 405 and no file; bearer tokens (401 without or with a wrong one; a non-loopback bind without one
# exits 2); and headless Chromium renders the page with the job and the worker, keeping a
# screenshot in out/dashboard.png. Every wait is bounded; every process is killed on exit.
set -u
cd "$(dirname "$0")/.." || exit 1
top=$(pwd)
BIN=$top/bin
for p in stf stf-master stf-worker; do
  [ -x "$BIN/$p" ] || { echo "e2e_http: $BIN/$p not built"; exit 1; }
done
for c in curl chromium idiff; do
  command -v $c >/dev/null || { echo "e2e_http: $c is not installed (make deps)"; exit 1; }
done
. tests/lib_e2e.sh
watchdog e2e_http 180

ep="ipc://$tmp/m.sock"
# start_http NAME OPTIONS...: a master with --http, its port in $port (from its log).
start_http() {
  local name=$1; shift
  "$BIN/stf-master" --bind "ipc://$tmp/$name.sock" --state "$tmp/$name.db" --out-root "$tmp" --heartbeat-ms 200 "$@" >"$tmp/$name.log" 2>&1 &
  pids+=("$!")
  http_pid=$!
  wait_for 5 grep -q 'dashboard on http://' "$tmp/$name.log" || { echo "FAIL $name: no dashboard"; cat "$tmp/$name.log"; exit 1; }
  port=$(grep -o 'dashboard on http://[^ ]*' "$tmp/$name.log" | sed 's|.*:\([0-9]*\)/$|\1|')
}
start_http m --http 127.0.0.1:0
url="http://127.0.0.1:$port"
stf() { timeout 60 "$BIN/stf" "$@" --master "$ep"; }
# code [CURL ARGS...] URL: the HTTP status; the body goes to $tmp/body.
code() { curl -s -m 10 -o "$tmp/body" -w '%{http_code}' "$@"; }
"$BIN/stf-worker" --connect "$ep" --heartbeat-ms 200 --name w1 --threads 3 >"$tmp/w1.log" 2>&1 &
pids+=("$!")
wait_for 10 sh -c "$BIN/stf workers --master $ep | grep -q name=w1"
check "the worker joined" 0 $?

# --- JSON: the same bytes as the CLI's --json ---------------------------------------------------
stf submit --frames 47-48 --out "$tmp/a_%04d.png" --set render.spp=4 --wait >/dev/null
check "job 1 (two frames, PNG) done" 0 $?
check "GET /api/jobs/1 is 200" 200 "$(code "$url/api/jobs/1")"
check "GET /api/jobs/1 is stf status 1 --json" "$(stf status 1 --json)" "$(cat "$tmp/body")"
check "GET /api/jobs is stf status --json" "$(stf status --json)" "$(curl -s "$url/api/jobs")"
check "GET /api/jobs/1/log is stf logs 1 --json" "$(stf logs 1 --json)" "$(curl -s "$url/api/jobs/1/log")"
before_last=$(curl -s "$url/api/jobs/1/log" | python3 -c 'import json,sys; print(json.load(sys.stdin)[-2]["seq"])')
check "GET /api/jobs/1/log?after=SEQ has the events after SEQ" '1 done' \
  "$(curl -s "$url/api/jobs/1/log?after=$before_last" | python3 -c 'import json,sys; e=json.load(sys.stdin); print(len(e), e[0]["event"])')"
check "GET /api/jobs/1/log?after=x is 400" 400 "$(code "$url/api/jobs/1/log?after=x")"
curl -s "$url/api/workers" >"$tmp/w.json"
stf workers --json >"$tmp/w.cli"
python3 - "$tmp/w.json" "$tmp/w.cli" "$(nproc)" <<'EOF'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
assert [list(w) for w in a] == [list(w) for w in b], (a, b)     # the same fields in the same order
key = lambda w: (w["name"], w["cores"], w["threads"], w["tiles_done"])
assert [key(w) for w in a] == [key(w) for w in b], (a, b)
assert [key(w)[:3] for w in a] == [("w1", int(sys.argv[3]), 3)], a   # its nproc cores, --threads 3
EOF
check "GET /api/workers has stf workers --json's fields and values (cores $(nproc), threads 3)" 0 $?
check "GET /api/jobs/1/latest.png is 200" 200 "$(code -D "$tmp/headers" "$url/api/jobs/1/latest.png")"
grep -qi '^content-type: image/png' "$tmp/headers"
check "as image/png" 0 $?
cp "$tmp/body" "$tmp/latest.png"
idiff -fail 0 -failpercent 0 -warn 0 "$tmp/latest.png" "$tmp/a_0048.png" >"$tmp/idiff.out" 2>&1
check "latest.png is the job's last frame, pixel for pixel as its .png output" 0 $?
idiff -fail 0 -failpercent 0 -warn 0 "$tmp/latest.png" "$tmp/a_0047.png" >"$tmp/idiff.out" 2>&1
check "and not the frame before it (the comparison can fail)" 1 "$([ $? -ne 0 ] && echo 1)"

# --- a big frame is shrunk; the preview follows the running job ----------------------------------
stf submit --frames 1-1000 --out "$tmp/b_%04d.exr" --set image.width=960 --set image.height=540 \
  --set render.spp=1 --priority 5 >/dev/null
wait_for 30 sh -c "[ \$(curl -s -o /dev/null -w '%{http_code}' $url/api/jobs/2/latest.png) = 200 ]"
check "a running job's first frame is shown" 0 $?
curl -s -o "$tmp/b1.png" "$url/api/jobs/2/latest.png"
check "a 960x540 frame is shown at 480x270" "480 270" \
  "$(python3 -c 'import struct,sys; d=open(sys.argv[1],"rb").read(); print(*struct.unpack(">II", d[16:24]))' "$tmp/b1.png")"
done1=$(stf status 2 | sed -n 's/^frames_done=//p')
wait_for 30 sh -c "[ \$($BIN/stf status 2 --master $ep | sed -n 's/^frames_done=//p') -gt $done1 ]"
curl -s -o "$tmp/b2.png" "$url/api/jobs/2/latest.png"
cmp -s "$tmp/b1.png" "$tmp/b2.png"
check "after another frame is written, latest.png shows the new one" 1 $?

# --- headless Chromium: the page shows the job and the worker -------------------------------------
mkdir -p out
chrome() {  # chrome ARGS...: headless Chromium as root, with a fresh profile in $tmp
  local profile; profile=$(mktemp -d "$tmp/chrome.XXXXXX")
  timeout 60 chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --user-data-dir="$profile" --virtual-time-budget=5000 "$@" 2>>"$tmp/chrome.err"
}
chrome --dump-dom "$url/" >"$tmp/dom.html"
check "chromium --dump-dom exits 0" 0 $?
python3 - "$tmp/dom.html" "$(nproc)" <<'EOF'
import re, sys
d = open(sys.argv[1]).read()
def cells(attr):
    m = re.search(r'<tr data-%s>(.*?)</tr>' % attr, d, re.S)
    return re.findall(r'<td[^>]*>(.*?)</td>', m.group(1), re.S) if m else None
j1, j2, w = cells('job="1"'), cells('job="2"'), cells('worker="w1"')
assert j1 and j1[1] == "done" and "2 / 2" in j1[4], j1
assert j2 and j2[1] == "running" and j2[2] == "5" and re.search(r"\d+ / 1000", j2[4]), j2
assert re.fullmatch(r"(\d+h )?(\d+m )?\d+s", j2[6]), j2      # the ETA
assert j1[2] == "0" and j1[3] == "teepee", j1                  # priority, scene
assert float(j1[7]) > 0, j1                                     # its last frame's stf:error
for j in (j1, j2):                                             # submitted, elapsed
    assert re.fullmatch(r"(\d{4}-\d\d-\d\d )?\d\d:\d\d:\d\d", j[8]), j
    assert re.fullmatch(r"(\d+h )?(\d+m )?\d+s", j[9]), j
assert w and w[1] in ("busy", "idle") and w[2:4] == [sys.argv[2], "3"] and int(w[4]) > 0, w
assert re.fullmatch(r"\d+s ago", w[7]), w                     # last seen
assert re.search(r'<figure data-job="2"><img [^>]*src="/api/jobs/2/latest.png\?done=\d+"', d), "no preview of job 2"
assert re.search(r'<figure data-job="1"><img [^>]*src="/api/jobs/1/latest.png\?done=2"', d), "no preview of job 1"
assert "updated" in d, "the page's script did not run"
EOF
check "the rendered DOM shows both jobs (state, priority, frames, ETA, error), the worker (state, cores, threads, tiles, last seen) and the previews" 0 $?
rm -f out/dashboard.png
# A loaded machine has had headless Chromium end without the file (CI beside a sanitizer run):
# up to three tries, each bounded, and its errors shown if none writes it.
for _ in 1 2 3; do
  chrome --window-size=1100,760 --screenshot="$top/out/dashboard.png" "$url/" >/dev/null
  [ -s out/dashboard.png ] && break
done
check "chromium wrote the screenshot out/dashboard.png" 0 "$([ -s out/dashboard.png ]; echo $?)"
[ -s out/dashboard.png ] || tail -n 5 "$tmp/chrome.err"

# --- cancel, and nothing else writes ----------------------------------------------------------------
check "GET cancel is 405" 405 "$(code "$url/api/jobs/2/cancel")"
check "POST /api/jobs is 405" 405 "$(code -X POST -H 'X-STF-Request: 1' "$url/api/jobs")"
check "DELETE /api/jobs/2 is 405" 405 "$(code -X DELETE "$url/api/jobs/2")"
check "POST cancel of the running job is 200" 200 "$(code -X POST -H 'X-STF-Request: 1' "$url/api/jobs/2/cancel")"
check "and says so" '{"job":2,"state":"cancelled"}' "$(cat "$tmp/body")"
check "the job is cancelled" cancelled "$(stf status 2 | sed -n 's/^state=//p')"
check "its log ends with cancelled" cancelled "$(stf logs 2 | tail -1 | cut -d' ' -f2)"
check "POST cancel again is 409" 409 "$(code -X POST -H 'X-STF-Request: 1' "$url/api/jobs/2/cancel")"
check "POST cancel of an unknown job is 404" 404 "$(code -X POST -H 'X-STF-Request: 1' "$url/api/jobs/77/cancel")"
check "and says \"unknown job 77\", as stf does" '{"error":"unknown job 77"}' "$(cat "$tmp/body")"

# --- unknown ids, odd paths, traversal ------------------------------------------------------------
for path in /api/jobs/77 /api/jobs/77/log /api/jobs/77/latest.png /api/jobs/0 /api/jobs/-1 \
            /api/jobs/01 /api/jobs/abc /api/jobs/1/other /api/jobs/1/ /api/nope /nope.html \
            /api/jobs/99999999999999999999999; do
  check "GET $path is 404" 404 "$(code "$url$path")"
done
for path in /../../../../etc/passwd /%2e%2e/%2e%2e/etc/passwd /dash.js/../../../etc/passwd \
            //etc/passwd /api/../../etc/passwd /..%2f..%2fetc%2fpasswd /master/dash/index.html \
            /dash.js%2f..%2f..%2fMakefile /Makefile /api/jobs/1/..%2f..%2f..%2fetc%2fpasswd; do
  c=$(code --path-as-is "$url$path")
  check "GET $path is 404 and no file" "404 0" "$c $(grep -c 'root:' "$tmp/body")"
done
# A %00 must not cut a path short: C string compares would take /dash.js%00.png for /dash.js.
for path in /dash.js%00.png /%00/../etc/passwd /api/jobs/1%00 /index.html%00/../../etc/passwd; do
  check "GET $path is 404" 404 "$(code --path-as-is "$url$path")"
done
check "GET /api/jobs/1/log?after=%00 is 400" 400 "$(code "$url/api/jobs/1/log?after=%00")"
# Escapes that decode to an asset's own name are that asset.
check "GET /dash%2ejs is the script" "200 1" "$(code "$url/dash%2ejs") $(grep -c 'master/dash/dash.js' "$tmp/body")"
long=$(head -c 100000 /dev/zero | tr '\0' a)
c=$(code --path-as-is "$url/$long")
check "a 100 KB path is refused (414 or 404)" 1 "$([ "$c" = 414 ] || [ "$c" = 404 ]; echo $((1 - $?)))"
c=$(code --path-as-is "$url/api/jobs/1$(printf '/..%.0s' $(seq 3000))/etc/passwd")
check "3000 /.. after a job is 404" 404 "$c"
for m in PUT PATCH OPTIONS TRACE CONNECT PROPFIND; do
  check "$m / is 405" 405 "$(code -X $m "$url/")"
done
check "HEAD /api/jobs/1 is 200 with no body" "200 0" "$(code -I "$url/api/jobs/1") $(grep -c '"id"' "$tmp/body")"
check "GET / is the page" "200 1" "$(code "$url/") $(grep -c '<title>spacetime-farm</title>' "$tmp/body")"
check "and the master still serves after all that" "$(stf status 1 --json)" "$(curl -s "$url/api/jobs/1")"

# --- tokens ----------------------------------------------------------------------------------------
"$BIN/stf-master" --bind "ipc://$tmp/n1.sock" --state :memory: --http 0.0.0.0:0 >"$tmp/n1.log" 2>&1
check "a non-loopback --http without --http-token exits 2" 2 $?
check "and says why" 1 "$(grep -c 'not a loopback address: it needs --http-token FILE' "$tmp/n1.log")"
printf 'short\n' >"$tmp/short.tok"; chmod 600 "$tmp/short.tok"
"$BIN/stf-master" --bind "ipc://$tmp/n2.sock" --state :memory: --http 0.0.0.0:0 --http-token "$tmp/short.tok" >"$tmp/n2.log" 2>&1
check "a token under 16 characters exits 2" 2 $?
printf 'correct-horse-battery-staple-42\n' >"$tmp/good.tok"; chmod 644 "$tmp/good.tok"
"$BIN/stf-master" --bind "ipc://$tmp/n3.sock" --state :memory: --http 0.0.0.0:0 --http-token "$tmp/good.tok" >"$tmp/n3.log" 2>&1
check "a token file readable by others exits 2" 2 $?
"$BIN/stf-master" --bind "ipc://$tmp/n4.sock" --state :memory: --http 127.0.0.1:99999 >"$tmp/n4.log" 2>&1
check "--http with a bad port exits 2" 2 $?
"$BIN/stf-master" --bind "ipc://$tmp/n5.sock" --state :memory: --http-token "$tmp/good.tok" >"$tmp/n5.log" 2>&1
check "--http-token without --http exits 2" 2 $?
chmod 600 "$tmp/good.tok"
start_http t --http 0.0.0.0:0 --http-token "$tmp/good.tok"
turl="http://127.0.0.1:$port"
check "with a token: no Authorization is 401" 401 "$(code "$turl/api/jobs")"
check "a wrong token is 401" 401 "$(code -H 'Authorization: Bearer correct-horse-battery-staple-43' "$turl/api/jobs")"
check "a prefix of the token is 401" 401 "$(code -H 'Authorization: Bearer correct-horse' "$turl/api/jobs")"
check "the token with a character more is 401" 401 "$(code -H 'Authorization: Bearer correct-horse-battery-staple-42x' "$turl/api/jobs")"
check "the token without Bearer is 401" 401 "$(code -H 'Authorization: correct-horse-battery-staple-42' "$turl/api/jobs")"
check "the page needs it too" 401 "$(code "$turl/")"
check "POST cancel without it is 401" 401 "$(code -X POST -H 'X-STF-Request: 1' "$turl/api/jobs/1/cancel")"
check "the right token is 200" "200 []" "$(code -H 'Authorization: Bearer correct-horse-battery-staple-42' "$turl/api/jobs") $(cat "$tmp/body")"
kill -TERM "$http_pid"
wait_for 5 exited "$http_pid"
check "a master with a dashboard stops on SIGTERM" 0 $?

[ $fail = 0 ] && echo "e2e_http: all passed" || { echo "e2e_http: FAILED; logs:"; tail -n 20 "$tmp"/*.log; }
exit $fail
