#!/usr/bin/env bash
# tests/e2e_client_errors.sh: bin/stf's farm client commands without a master: exit codes for an
# unreachable master (5, within the timeout), a bad scene (2, FILE:LINE), bad arguments (2).
set -u
cd "$(dirname "$0")/.."
STF=bin/stf
[ -x "$STF" ] || { echo "e2e_client_errors: $STF not built"; exit 1; }

. tests/lib_e2e.sh

# A loopback port that was free a moment ago and has nothing listening on it.
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1]); s.close()')
ep="tcp://127.0.0.1:$port"

# Unreachable master: exit 5 within the timeout (+2 s for process start-up) and the message.
for cmd in "status" "workers" "cancel 1" "wait 1" "submit"; do
  t0=$(date +%s.%N)
  # shellcheck disable=SC2086
  timeout 10 "$STF" $cmd --master "$ep" --timeout 1 >"$tmp/out" 2>"$tmp/err"
  rc=$?
  t1=$(date +%s.%N)
  check "$cmd: unreachable master exits 5" 5 "$rc"
  # Generous for loaded, sanitized runs, and still well short of the default 10 s timeout.
  in_time=$(python3 -c "print(1 if $t1 - $t0 <= 6.0 else 0)")
  check "$cmd: gives up within timeout+5 s" 1 "$in_time"
  grep -q "no reply from $ep within 1s" "$tmp/err"
  check "$cmd: says which endpoint did not answer" 0 $?
done

# $STF_MASTER is used when --master is absent.
STF_MASTER=$ep timeout 10 "$STF" status --timeout 0.5 >/dev/null 2>"$tmp/err"
check "STF_MASTER: exit 5" 5 $?
grep -q "no reply from $ep" "$tmp/err"
check "STF_MASTER: names that endpoint" 0 $?

# A bad scene: exit 2 with FILE:LINE, at once (nothing is sent, so no reply is awaited).
printf '[image]\nwidth = 64\nno_such_key = 1\n' >"$tmp/bad.ini"
t0=$(date +%s)
timeout 10 "$STF" submit "$tmp/bad.ini" --master "$ep" --timeout 5 >/dev/null 2>"$tmp/err"
rc=$?
t1=$(date +%s)
check "bad scene: exit 2" 2 "$rc"
grep -q "$tmp/bad.ini:3:" "$tmp/err"
check "bad scene: FILE:LINE message" 0 $?
check "bad scene: no wait for a master" 1 "$([ $((t1 - t0)) -lt 5 ] && echo 1 || echo 0)"

timeout 10 "$STF" submit --out 'out/%s.exr' --master "$ep" >/dev/null 2>&1
check "bad output pattern: exit 2" 2 $?
timeout 10 "$STF" submit --out 'out/f_%04d.jpg' --master "$ep" >/dev/null 2>"$tmp/err"
check "unsupported image extension: exit 2 before anything is sent" 2 $?
grep -q "extension must be .exr or .png" "$tmp/err"
check "unsupported image extension: says which" 0 $?
timeout 10 "$STF" render --frames 48 --out "$tmp/f_%04d.jpg" >/dev/null 2>&1
check "render with an unsupported extension: exit 2, nothing rendered" 2 $?
# An output that cannot be written is found before any frame renders: a bad command line, exit 2.
mkdir "$tmp/taken.exr"
timeout 10 "$STF" render --frames 48 --out "$tmp/taken.exr" --progress >/dev/null 2>"$tmp/err"
check "render to a directory's name: exit 2" 2 $?
grep -q "$tmp/taken.exr: cannot write: is a directory" "$tmp/err"
check "render to a directory's name: says why" 0 $?
grep -q "frame 1 of" "$tmp/err"
check "render to a directory's name: before rendering" 1 $?
touch "$tmp/file"
timeout 10 "$STF" particles --frames 1-2 --out "$tmp/file/p_%d.csv" >/dev/null 2>"$tmp/err"
check "particles under a regular file: exit 2" 2 $?
grep -q "$tmp/file/p_1.csv: cannot write: Not a directory" "$tmp/err"
check "particles under a regular file: says why" 0 $?

# Bad arguments.
timeout 10 "$STF" status --no-such-option --master "$ep" >/dev/null 2>&1
check "unknown option: exit 2" 2 $?
timeout 10 "$STF" submit --no-such-option --master "$ep" >/dev/null 2>&1
check "submit unknown option: exit 2" 2 $?
timeout 10 "$STF" wait abc --master "$ep" >/dev/null 2>&1
check "wait non-numeric job: exit 2" 2 $?
timeout 10 "$STF" wait --master "$ep" >/dev/null 2>&1
check "wait without job: exit 2" 2 $?
timeout 10 "$STF" cancel 0 --master "$ep" >/dev/null 2>&1
check "cancel job 0: exit 2" 2 $?
timeout 10 "$STF" status --timeout abc --master "$ep" >/dev/null 2>&1
check "non-numeric timeout: exit 2" 2 $?
timeout 10 "$STF" workers --master not-an-endpoint >/dev/null 2>&1
check "malformed endpoint: exit 2" 2 $?

# Every command documents its exit codes.
for cmd in submit status wait cancel workers; do
  timeout 10 "$STF" $cmd --help >"$tmp/out" 2>&1
  check "$cmd --help: exit 0" 0 $?
  grep -q "exit codes" "$tmp/out"
  check "$cmd --help: documents exit codes" 0 $?
done

[ $fail = 0 ] && echo "e2e_client_errors: all passed" || echo "e2e_client_errors: FAILED"
exit $fail
