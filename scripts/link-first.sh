#!/usr/bin/env bash
# scripts/link-first.sh: prints, for the Makefile's link of a module, the paths of the N shared
# libraries (default 16) among MODULE's dependencies that carry the most symbol relocations,
# most first. The Makefile links them first so that they head the module's search list.
#
# Why: dlopen resolves every symbol of every library it loads (bin/stf-oiio.so pulls in about
# 260, through OpenCV and GDAL) by walking the search list in order until a library defines it.
# Large C++ libraries mostly bind to themselves (templates, vtables, typeinfo), so a library
# deep in the list pays that walk for each of its tens of thousands of relocations. The order
# changes only which of several identical copies of an inline C++ definition a reference binds
# to, as any link order does. Prints nothing (a plain link) if ldd or readelf is missing.
#   usage: scripts/link-first.sh MODULE [N]
set -u
mod=$1
n=${2:-16}
command -v ldd >/dev/null && command -v readelf >/dev/null || exit 0
libs=$(ldd "$mod" 2>/dev/null | awk '$2 == "=>" && $3 ~ /^\// {print $3}')
[ -n "$libs" ] || exit 0
# Per library, the relocations that need a symbol lookup: all but the relative ones.
# shellcheck disable=SC2086
readelf -rW $libs 2>/dev/null |
    awk '/^File: / {lib = $2; c[lib] = 0; next}
         lib != "" && /^[0-9a-f]+ +[0-9a-f]+ +R_/ && !/_RELATIVE/ {c[lib]++}
         END {for (l in c) print c[l], l}' |
    sort -k1,1nr -k2,2 | head -n "$n" | awk '{print $2}'
