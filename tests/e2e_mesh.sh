#!/usr/bin/env bash
# tests/e2e_mesh.sh: meshes from OBJ files. A bad OBJ is `FILE:LINE: message` and exit 2 with
# nothing rendered, in stf render and at the master's SUBMIT; a farm (master + worker on ipc://,
# the mesh read by the master and sent in the JOB, the worker reading no file) renders a holdout
# and a plain mesh bit for bit as one process does, with a relative mesh.file resolved where
# stf submit runs. Every wait is bounded; every process is killed on exit.
set -u
cd "$(dirname "$0")/.." || exit 1
BIN=$(pwd)/bin
for p in stf stf-master stf-worker; do
  [ -x "$BIN/$p" ] || { echo "e2e_mesh: $BIN/$p not built"; exit 1; }
done
command -v idiff >/dev/null || { echo "e2e_mesh: idiff (openimageio-tools) not installed"; exit 1; }
. tests/lib_e2e.sh
watchdog e2e_mesh 120

SMALL=(--set image.width=64 --set image.height=48 --set render.spp=2)
render() { timeout 60 "$BIN/stf" render --quiet "${SMALL[@]}" "$@"; }
printf 'v -0.2 2.2 2\nv 0.2 2.2 2\nv 0.2 2.8 2\nv -0.2 2.8 2\nf 1 2 3\nf 1 3 4\n' >"$tmp/quad.obj"
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\n# the face below has an index past the vertices\nf 1 2 4\n' >"$tmp/bad.obj"
MESH=(--set "mesh.file=$tmp/quad.obj" --set mesh.holdout=1 --set image.transparent=1
      --set mesh2.file=quad.obj --set mesh2.position=0.6,-0.4,0 --set mesh2.rotate=0,30,0)

render --frames 40 --out "$tmp/bad_%04d.exr" --set "mesh.file=$tmp/bad.obj" 2>"$tmp/bad.err"
check "a bad OBJ: stf render exits 2" 2 $?
check "with FILE:LINE: message" \
  "stf: error: $tmp/bad.obj:5: face refers to vertex 4, but 3 vertices are defined before it (mesh.file)" \
  "$(cat "$tmp/bad.err")"
check "and nothing rendered" 0 "$(ls "$tmp"/bad_*.exr 2>/dev/null | wc -l)"
render --frames 40 --out "$tmp/miss_%04d.exr" --set "mesh4.file=$tmp/none.obj" 2>"$tmp/miss.err"
check "a missing OBJ: exit 2, naming it" \
  "2 stf: error: $tmp/none.obj: cannot open: No such file or directory (mesh4.file)" "$? $(cat "$tmp/miss.err")"

(cd "$tmp" && render --frames 40-41 --out "$tmp/l_%04d.exr" "${MESH[@]}")
check "stf render with two meshes exits 0" 0 $?
render --frames 40 --out "$tmp/n_%04d.exr" --set image.transparent=1
same_frames "$tmp/n" "$tmp/l" 40 40
check "the meshes are in the picture (the comparison tells it from the frame without them)" 1 $?

ep="ipc://$tmp/m.sock"
"$BIN/stf-master" --bind "$ep" --state "$tmp/state.db" --out-root "$tmp" --heartbeat-ms 200 >"$tmp/m.log" 2>&1 &
pids+=("$!")
stf() { timeout 30 "$BIN/stf" "$@" --master "$ep"; }
wait_for 5 stf status --timeout 0.5
check "master up" 0 $?
# The worker runs where the mesh files are not: its working directory is empty.
# The subshell itself becomes the worker (exec), so that $! is the worker's pid and the exit trap
# kills it: behind `mkdir && (...) &` the pid would be a parent shell's, and the worker would
# outlive the test.
mkdir "$tmp/w"
(cd "$tmp/w" && exec "$BIN/stf-worker" --connect "$ep" --heartbeat-ms 200 --name w1 --threads 2) >"$tmp/w1.log" 2>&1 &
pids+=("$!")
out=$(cd "$tmp" && stf submit --frames 40-41 --out "$tmp/f_%04d.exr" "${SMALL[@]}" "${MESH[@]}" --wait --timeout 30)
check "farm job with meshes completes" "state=done" "$(echo "$out" | tail -1)"
same_frames "$tmp/f" "$tmp/l" 40 41
check "farm: the frames are the one-process frames, bit for bit" 0 $?
out=$(stf submit --frames 40 --out "$tmp/fb_%04d.exr" "${SMALL[@]}" --set "mesh.file=$tmp/bad.obj" 2>&1)
check "farm: a bad OBJ is refused at submit (exit 2)" 2 $?
check "with FILE:LINE:" 1 "$(echo "$out" | grep -c "$tmp/bad.obj:5: face refers to vertex 4")"

[ $fail = 0 ] && echo "e2e_mesh: all passed" || { echo "e2e_mesh: FAILED; logs:"; tail -n 20 "$tmp"/*.log; }
exit $fail
