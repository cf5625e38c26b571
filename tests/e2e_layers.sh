#!/usr/bin/env bash
# tests/e2e_layers.sh: scripts/check-layers.sh passes on this tree and fails, naming the file or
# the binary, on what it must refuse: an include that points up a layer, one that does not name
# its folder (both planted in a copy of the sources), a layer's library that calls a function of
# a higher layer (planted in a copy of libcommon.a), a program whose LAYERS_x list a layer it
# must never link, and a program that links a layer its list leaves out (the real binaries,
# described wrongly).
set -u
cd "$(dirname "$0")/.." || exit 1
top=$(pwd)
BUILD=${BUILD:-build/release}
. tests/lib_e2e.sh

LIBS="common=$top/$BUILD/libcommon.a protocol=$top/$BUILD/libprotocol.a"
LIBS="$LIBS worker=$top/$BUILD/libworker.a master=$top/$BUILD/libmaster.a"
PROGS_OK="stf=master+worker+protocol+common stf-master=master+protocol+common"
PROGS_OK="$PROGS_OK stf-worker=worker+protocol+common"
for l in $LIBS; do [ -f "${l#*=}" ] || { echo "e2e_layers: ${l#*=} not built"; exit 1; }; done
layers() {  # layers ROOT PROGS: runs ROOT's check-layers.sh; its output in $tmp/out
  LIBS="$LIBS" PROGS="$2" BIN="$top/bin" bash "$1/scripts/check-layers.sh" >"$tmp/out" 2>&1
}

layers "$top" "$PROGS_OK"
check "this tree passes" 0 $?

# A copy of the layers' sources, with one bad include planted at a time.
mkdir -p "$tmp/tree/scripts"
cp scripts/check-layers.sh "$tmp/tree/scripts/"
cp -r common protocol worker master "$tmp/tree/"
printf '#include "worker/kdtree.h"\n' >>"$tmp/tree/common/log.c"
layers "$tmp/tree" "$PROGS_OK"
check "an upward include fails" 1 $?
grep -q 'common/log.c:[0-9]*: include "worker/kdtree.h" points up from common to worker' "$tmp/out"
check "and names the file, the include and both layers" 0 $?
cp common/log.c "$tmp/tree/common/log.c"
printf '#include "kdtree.h"\n' >>"$tmp/tree/worker/frames.c"
layers "$tmp/tree" "$PROGS_OK"
check "an include without its folder fails" 1 $?
grep -q 'worker/frames.c:[0-9]*: include "kdtree.h" does not name its folder' "$tmp/out"
check "and says so" 0 $?

# A call up that no include shows: a copy of libcommon.a with an object that declares a worker
# function in place and calls it.
cp "$top/$BUILD/libcommon.a" "$tmp/libcommon.a"
printf 'double gas_erf(double);\ndouble probe_up(double x);\ndouble probe_up(double x) { return gas_erf(x); }\n' |
  cc -c -x c - -o "$tmp/probe_up.o" && ar rc "$tmp/libcommon.a" "$tmp/probe_up.o"
check "the planted object is in the copy" 0 $?
LIBS="${LIBS/common=$top\/$BUILD\/libcommon.a/common=$tmp/libcommon.a}" PROGS="$PROGS_OK" BIN="$top/bin" \
  bash "$top/scripts/check-layers.sh" >"$tmp/out" 2>&1
check "a library that calls up a layer fails" 1 $?
grep -q "libcommon.a (common) uses the worker layer above it: gas_erf (probe_up.o)" "$tmp/out"
check "and names the library, the layer, the symbol and the object" 0 $?

# Links: the real binaries against wrong descriptions.
layers "$top" "stf-master=master+worker+protocol+common"
check "a master allowed the worker layer fails" 1 $?
grep -q 'LAYERS_stf-master lists the worker layer, which stf-master must never link' "$tmp/out"
check "and says the master must never link it" 0 $?
layers "$top" "stf-worker=worker+master+protocol+common"
check "a worker allowed the master layer fails" 1 $?
layers "$top" "stf=master+protocol+common"
check "a program linking a layer its list leaves out fails" 1 $?
grep -q 'bin/stf links the worker layer, which it must not: ' "$tmp/out"
check "and names the binary, the layer and its symbols" 0 $?

[ $fail = 0 ] && echo "e2e_layers: all passed"
exit $fail
