#!/usr/bin/env bash
# tests/e2e_install.sh: `make install PREFIX=/usr/local DESTDIR=TMP` puts exactly the programs,
# the OpenImageIO module, the farm scripts and the man pages in place; the installed programs
# work from another directory with the checkout out of their way (the module they load is the
# installed one, seen with strace), and the installed local-farm.sh renders a job on a
# two-worker farm of installed programs, pixel-identical to bin/stf render; the man pages
# render with `man -l` without a warning; `make uninstall` removes exactly what was installed
# and leaves a file that was there before.
set -u
cd "$(dirname "$0")/.." || exit 1
BUILD=${BUILD:-build/release}
for p in bin/stf bin/stf-master bin/stf-worker; do
  [ -x "$p" ] || { echo "e2e_install: $p not built"; exit 1; }
done
. tests/lib_e2e.sh
watchdog e2e_install 240
# The same build as the caller's (a sanitizer build stays one), never a nested jobserver.
san=${BUILD#build/san-}
make_args=(--no-print-directory -s)
[ "$san" != "$BUILD" ] && make_args+=("SANITIZE=${san//-/,}")
unset MAKEFLAGS MFLAGS MAKELEVEL
dest=$tmp/root prefix=/usr/local
p=$dest$prefix
mkdir -p "$p/bin"
echo keep >"$p/bin/not-ours"

make "${make_args[@]}" install PREFIX=$prefix DESTDIR="$dest" >"$tmp/install.log" 2>&1
check "make install exits 0" 0 $?
expect="bin/stf bin/stf-master bin/stf-worker bin/not-ours lib/spacetime-farm/stf-oiio.so
share/man/man1/stf.1 share/man/man1/stf-master.1 share/man/man1/stf-worker.1
share/spacetime-farm/local-farm.sh share/spacetime-farm/workers-ssh.sh
share/spacetime-farm/workers.sbatch"
[ -f scripts/blender/stf_export.py ] && expect="$expect share/spacetime-farm/blender/stf_export.py"
[ -f common/vdb_openvdb.cpp ] && expect="$expect lib/spacetime-farm/stf-vdb.so"
check "the installed files are exactly the expected ones" \
  "$(echo "$expect" | tr ' ' '\n' | sed '/^$/d' | sort | xargs)" \
  "$(cd "$p" && find . -type f | sed 's|^\./||' | sort | xargs)"
check "the installed programs and scripts are executable" "" \
  "$(for f in bin/stf bin/stf-master bin/stf-worker share/spacetime-farm/local-farm.sh; do [ -x "$p/$f" ] || echo "$f"; done)"

# An installed stf render, from a directory that is not the checkout, loads the installed module.
mkdir -p "$tmp/elsewhere"
small=(--frames 48 --set image.width=40 --set image.height=30 --set render.spp=2)
# LeakSanitizer cannot run under ptrace (it exits 1 under strace), so a sanitizer build's leak
# check is off for this one traced run; every other run of the programs keeps it.
( cd "$tmp/elsewhere" && ASAN_OPTIONS=${ASAN_OPTIONS:+$ASAN_OPTIONS:}detect_leaks=0 \
    strace -f -qq -z -e trace=openat -o "$tmp/strace.log" \
    "$p/bin/stf" render "${small[@]}" --threads 1 --out inst_%04d.exr ) >"$tmp/render.log" 2>&1
check "the installed stf render exits 0 from another directory" 0 $?
# -z: only the opens that succeeded. Without it, an open by the loader's thread is split into
# "<unfinished ...>" and "resumed> ... ENOENT" lines when other threads run, and the first line
# of a failed try read as the module loaded.
mod=$(grep 'stf-oiio.so' "$tmp/strace.log" | head -1 | sed 's/.*openat([^"]*"\([^"]*\)".*/\1/')
check "it loaded the installed module" "$(realpath "$p/lib/spacetime-farm/stf-oiio.so")" \
  "$(realpath -m "$mod")"
bin/stf render "${small[@]}" --threads 1 --out "$tmp/ref_%04d.exr" >/dev/null 2>&1
same_frames "$tmp/elsewhere/inst" "$tmp/ref" 48 48
check "its frame is pixel-identical to the checkout's bin/stf render" 0 $?

# A two-worker farm of installed programs, through the installed local-farm.sh.
( cd "$tmp/elsewhere" && WORKERS=2 THREADS=1 FARM_TIMEOUT=120 \
    "$p/share/spacetime-farm/local-farm.sh" --frames 47-48 --set image.width=40 \
    --set image.height=30 --set render.spp=2 --out farm_%04d.exr ) >"$tmp/farm.log" 2>&1
check "the installed local-farm.sh renders a job on two installed workers" 0 $?
bin/stf render --frames 47-48 --set image.width=40 --set image.height=30 --set render.spp=2 \
  --threads 1 --out "$tmp/ref_%04d.exr" >/dev/null 2>&1
same_frames "$tmp/elsewhere/farm" "$tmp/ref" 47 48
check "the farm's frames are pixel-identical to bin/stf render" 0 $?

for m in stf:--master stf-master:--bind stf-worker:--connect; do
  opt=${m#*:} m=${m%%:*}
  MANWIDTH=80 man --warnings -l "$p/share/man/man1/$m.1" >"$tmp/man.out" 2>"$tmp/man.err"
  check "man -l $m.1 renders" 0 $?
  check "man -l $m.1: no warnings" "" "$(cat "$tmp/man.err")"
  grep -q -- "$opt" "$tmp/man.out"
  check "$m.1 lists its options ($opt)" 0 $?
done
MANWIDTH=80 man -l "$p/share/man/man1/stf.1" 2>/dev/null | grep -q '^ *stf submit$'
check "stf.1 has a section for each subcommand (stf submit)" 0 $?

make "${make_args[@]}" uninstall PREFIX=$prefix DESTDIR="$dest" >"$tmp/uninstall.log" 2>&1
check "make uninstall exits 0" 0 $?
check "make uninstall leaves only the file that was there before" "bin/not-ours" \
  "$(cd "$p" && find . -type f | sed 's|^\./||' | sort | xargs)"
check "make uninstall removes the project's own folders" "" \
  "$(cd "$p" && find . -type d -name spacetime-farm)"
exit $fail
