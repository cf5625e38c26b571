#!/usr/bin/env bash
# tests/e2e_curve.sh: a CURVE master (--curve-key, --curve-allow) on ipc:// in a temporary
# folder: listed workers and clients work and render the same pixels as stf render; an unlisted
# key and a plain (no CURVE) client get nothing, and the refusal is logged; key files are made by
# stf keygen and checked. Every wait is bounded; every process started here is killed on exit.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
. tests/lib_e2e.sh
stf() { timeout 30 "$BIN/stf" "$@"; }

# Keys: one pair each for the master, a worker, a client, and a stranger.
for k in master worker client stranger; do stf keygen "$tmp/$k.key" >/dev/null; done
check "keygen: the key pair is private (0600)" 600 "$(stat -c %a "$tmp/master.key")"
grep -q '^secret = ' "$tmp/master.key.pub"
check "keygen: the .pub file has no secret" 1 $?
stf keygen "$tmp/master.key" >/dev/null 2>"$tmp/err"
check "keygen: refuses to overwrite (exit 1)" 1 $?
cat "$tmp/worker.key.pub" "$tmp/client.key.pub" >"$tmp/allow"
# A key pair whose halves do not belong together; an allow file with a secret in it; a syntax
# error before a bad key (the first problem is the one named).
{ grep '^\[\|^public' "$tmp/worker.key"; grep '^secret' "$tmp/client.key"; } >"$tmp/mixed.key"
cat "$tmp/worker.key" "$tmp/client.key.pub" >"$tmp/leaky"
printf '[curve]\nfoo\npublic = bad\n' >"$tmp/two"

ep="ipc://$tmp/m.sock"
printf '[curve]\npublic = not-a-key\n' >"$tmp/bad.pub"
"$BIN/stf-master" --bind "$ep" --state :memory: --out-root "$tmp" --curve-key "$tmp/master.key" --curve-allow "$tmp/bad.pub" \
  >/dev/null 2>"$tmp/err"
check "master: a bad allow file exits 2" 2 $?
grep -q "bad.pub:2: public: not a 40-character Z85 CURVE key" "$tmp/err"
check "master: and names its line" 0 $?
"$BIN/stf-master" --bind "$ep" --state :memory: --out-root "$tmp" --curve-key "$tmp/master.key" >/dev/null 2>&1
check "master: --curve-key without --curve-allow exits 2" 2 $?
"$BIN/stf-master" --bind "$ep" --state :memory: --out-root "$tmp" --curve-key "$tmp/master.key.pub" --curve-allow "$tmp/allow" \
  >/dev/null 2>"$tmp/err"
check "master: a public key where a pair is needed exits 2" 2 $?
"$BIN/stf-master" --bind "$ep" --state :memory: --out-root "$tmp" --curve-key "$tmp/mixed.key" --curve-allow "$tmp/allow" \
  >/dev/null 2>"$tmp/err"
check "master: a pair whose public key is not its secret's exits 2" 2 $?
grep -q "mixed.key: the public key is not the secret key's" "$tmp/err"
check "master: and says so" 0 $?
"$BIN/stf-master" --bind "$ep" --state :memory: --out-root "$tmp" --curve-key "$tmp/master.key" --curve-allow "$tmp/leaky" \
  >/dev/null 2>"$tmp/err"
grep -q "leaky:4: a secret key in an allow list" "$tmp/err"
check "master: an allow file with a secret key in it is refused" 0 $?
"$BIN/stf-master" --bind "$ep" --state :memory: --out-root "$tmp" --curve-key "$tmp/master.key" --curve-allow "$tmp/two" \
  >/dev/null 2>"$tmp/err"
grep -q "two:2: syntax error" "$tmp/err"
check "master: the first bad line is the one named" 0 $?

"$BIN/stf-master" --bind "$ep" --state :memory: --out-root "$tmp" --heartbeat-ms 200 --curve-key "$tmp/master.key" \
  --curve-allow "$tmp/allow" >"$tmp/m.log" 2>&1 &
master_pid=$!
pids+=("$master_pid")
"$BIN/stf-worker" --connect "$ep" --name good --curve-key "$tmp/worker.key" \
  --curve-server "$tmp/master.key.pub" >"$tmp/good.log" 2>&1 &
pids+=("$!")
"$BIN/stf-worker" --connect "$ep" --name plain >"$tmp/plain.log" 2>&1 &
pids+=("$!")
"$BIN/stf-worker" --connect "$ep" --name stranger --curve-key "$tmp/stranger.key" \
  --curve-server "$tmp/master.key.pub" >"$tmp/stranger.log" 2>&1 &
pids+=("$!")
export STF_CURVE_KEY=$tmp/client.key STF_CURVE_SERVER=$tmp/master.key.pub
for _ in $(seq 100); do grep -q 'worker good joined' "$tmp/m.log" && break; sleep 0.1; done
check "a listed worker joins" 1 "$(grep -c 'worker good joined' "$tmp/m.log")"

SMALL=(--set image.width=48 --set image.height=36 --set render.spp=2 --set image.exr_half=0)
stf submit --master "$ep" --frames 2 --out "$tmp/f_%04d.exr" "${SMALL[@]}" --wait --timeout 20 \
  >/dev/null
check "a listed client's job completes (keys from \$STF_CURVE_*)" 0 $?
stf render --frames 2 --out "$tmp/r_%04d.exr" "${SMALL[@]}" --quiet
idiff -fail 0 -failpercent 0 -warn 0 "$tmp/f_0002.exr" "$tmp/r_0002.exr" >/dev/null 2>&1
check "its frame is pixel-identical to stf render" 0 $?
names=$(stf workers --master "$ep" | sed -n 's/^name=//p' | sort | tr '\n' ' ')
check "only the listed worker is known" "good " "$names"
grep -q 'refused a client' "$tmp/m.log"
check "the stranger's key was refused and logged" 0 $?

stf status --master "$ep" --curve-key "$tmp/stranger.key" --timeout 1 >/dev/null 2>&1
check "an unlisted client gets no answer (exit 5)" 5 $?
STF_CURVE_KEY='' STF_CURVE_SERVER='' stf status --master "$ep" --timeout 1 >/dev/null 2>&1
check "a plain client gets no answer (exit 5)" 5 $?
stf status --master "$ep" --curve-server "$tmp/bad.pub" >/dev/null 2>"$tmp/err"
check "a client with a bad server key file exits 2" 2 $?
STF_CURVE_SERVER='' stf status --master "$ep" >/dev/null 2>&1
check "a client with a key but no server key exits 2" 2 $?
stf status --master "$ep" --curve-server "$tmp/master.key" >/dev/null 2>"$tmp/err"
check "a client given the master's key pair, not its .pub, exits 2" 2 $?

kill -TERM "$master_pid"
for _ in $(seq 50); do exited "$master_pid" && break; sleep 0.1; done
exited "$master_pid"
check "the CURVE master stops on SIGTERM within 5 s" 0 $?
wait "$master_pid" 2>/dev/null
check "and exits 0" 0 $?

[ "$fail" = 0 ] && echo "e2e_curve: all passed" || { echo "e2e_curve: FAILED"; tail -n 20 "$tmp"/*.log; }
exit "$fail"
