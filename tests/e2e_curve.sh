#!/usr/bin/env bash
# tests/e2e_curve.sh: a CURVE master (--curve-key, --curve-allow) on ipc:// in a temporary
# folder: listed workers and clients work and render the same pixels as stf render; an unlisted
# key, another master's public key and a plain (no CURVE) peer are refused, each told in one
# "authentication failed" line what to check, and the master logs whether a worker (by name) or
# a client was refused, with its .pub key; key files are made by stf keygen and checked. Every
# wait is bounded; every process started here is killed on exit.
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
stranger_pid=$!
pids+=("$stranger_pid")
"$BIN/stf-worker" --connect "$ep" --name wrongserver --curve-key "$tmp/worker.key" \
  --curve-server "$tmp/client.key.pub" >"$tmp/wrongserver.log" 2>&1 &
wrong_pid=$!
pids+=("$wrong_pid")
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
# Refused workers say so in one line, with what to check, and stop (exit 1), bounded to 10 s.
pubkey() { sed -n 's/^public *= *//p' "$1"; }
for w in stranger:$stranger_pid wrongserver:$wrong_pid; do
  name=${w%%:*} pid=${w#*:}
  for _ in $(seq 100); do exited "$pid" && break; sleep 0.1; done
  exited "$pid"
  check "worker $name: stops once refused" 0 $?
  wait "$pid" 2>/dev/null
  check "worker $name: exit 1" 1 $?
  check "worker $name: one error line" 1 "$(grep -c 'error:' "$tmp/$name.log")"
done
grep -qF "error: authentication failed: the master's --curve-allow does not list this key ($(pubkey "$tmp/stranger.key.pub")); check --curve-key" "$tmp/stranger.log"
check "worker stranger: names authentication, its key and --curve-key" 0 $?
grep -q "error: authentication failed: the master closed the connection during the CURVE handshake 3 times; check that --curve-server is this master's public key" "$tmp/wrongserver.log"
check "worker wrongserver: names authentication and --curve-server" 0 $?
grep -q "error: authentication failed: .*(then leave out --curve-key and --curve-server)\$" "$tmp/wrongserver.log"
check "worker wrongserver: the whole message, not cut short" 0 $?
# The mismatch, or (when the master hung up first) the repeated failure: both name --curve-key.
# The repeated failure takes three reconnects (1 s, then 2 s apart), which a loaded machine can
# stretch past the waits above: a bounded wait of its own.
plainerr="error: authentication failed: the master (requires CURVE; give --curve-key FILE|closed the connection during the handshake 3 times; it may require CURVE: give --curve-key FILE)"
for _ in $(seq 150); do grep -qE "$plainerr" "$tmp/plain.log" && break; sleep 0.1; done
grep -qE "$plainerr" "$tmp/plain.log"
check "worker plain: names authentication and --curve-key" 0 $?
# The master says who it refused: a worker (by name) or a client, with the .pub form of the key.
grep -qF "refused a worker stranger (pid $stranger_pid) from " "$tmp/m.log" &&
  grep -qF "its CURVE public key $(pubkey "$tmp/stranger.key.pub") is not in --curve-allow" "$tmp/m.log"
check "master: logs the refused worker, its name and its .pub key" 0 $?
grep -q "authentication failed for a worker or client on .*: its CURVE HELLO did not open: its --curve-server is not this master's public key" "$tmp/m.log"
check "master: logs a peer holding another server key" 0 $?

stf status --master "$ep" --curve-key "$tmp/stranger.key" --timeout 5 >/dev/null 2>"$tmp/err"
check "an unlisted client is refused (exit 1)" 1 $?
check "and says so in one line, with its key" "stf: error: authentication failed: the master's --curve-allow does not list this key ($(pubkey "$tmp/stranger.key.pub")); check --curve-key, or add its .pub to the master's allow list" "$(cat "$tmp/err")"
grep -F "refused a client from " "$tmp/m.log" | grep -qF -e "$(pubkey "$tmp/stranger.key.pub")"
check "master: logs the refused client as a client" 0 $?
STF_CURVE_KEY='' STF_CURVE_SERVER='' stf status --master "$ep" --timeout 5 >/dev/null 2>"$tmp/err"
check "a plain client is refused (exit 1)" 1 $?
grep -qE '^stf: error: authentication failed: the master (requires CURVE; give --curve-key FILE|closed the connection during the handshake 3 times; it may require CURVE: give --curve-key FILE)' "$tmp/err"
check "and is told to give --curve-key and --curve-server" 0 $?
# The master sees the mismatch, or only the broken pipe when the peer noticed first.
noplain='authentication failed for a worker or client on .*: (it does not use CURVE|the peer broke the handshake off \(it may not use CURVE)'
for _ in $(seq 40); do grep -qE "$noplain" "$tmp/m.log" && break; sleep 0.05; done
grep -qE "$noplain" "$tmp/m.log"
check "master: logs a peer without CURVE" 0 $?
stf status --master "$ep" --curve-server "$tmp/worker.key.pub" --timeout 5 >/dev/null 2>"$tmp/err"
check "a client with another server key is refused (exit 1)" 1 $?
grep -q '^stf: error: authentication failed: .*check that --curve-server is this master' "$tmp/err"
check "and is told to check --curve-server" 0 $?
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

# A CURVE client against a master without CURVE is told to leave the keys out.
"$BIN/stf-master" --bind "$ep" --state :memory: --out-root "$tmp" >"$tmp/plainm.log" 2>&1 &
pids+=("$!")
for _ in $(seq 50); do STF_CURVE_KEY='' STF_CURVE_SERVER='' stf workers --master "$ep" --timeout 0.2 >/dev/null 2>&1 && break; done
stf status --master "$ep" --timeout 5 >/dev/null 2>"$tmp/err"
check "a CURVE client of a plain master is refused (exit 1)" 1 $?
# The mismatch itself, or (when the master hung up first) the repeated failure naming it too.
grep -qE '^stf: error: authentication failed: (the master does not use CURVE; leave out --curve-key and --curve-server|.*runs without CURVE \(then leave out --curve-key and --curve-server\))' "$tmp/err"
check "and is told to leave out the keys" 0 $?

[ "$fail" = 0 ] && echo "e2e_curve: all passed" || { echo "e2e_curve: FAILED"; tail -n 20 "$tmp"/*.log; }
exit "$fail"
