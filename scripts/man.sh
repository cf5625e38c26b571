#!/usr/bin/env bash
# scripts/man.sh: writes a program's man page from its --help, with Debian's help2man (run by
# `make man`, which `make all` runs: the pages are built, never committed).
#
# usage: scripts/man.sh PROGRAM OUT.1 VERSION
#   PROGRAM is bin/stf, bin/stf-master or bin/stf-worker. The SYNOPSIS is the --help's usage
#   lines, the DESCRIPTION the rest of it; bin/stf's page also gets a SUBCOMMANDS section with
#   the own --help of every command its --help lists, so that `man stf` holds what
#   `stf CMD --help` says. Exit 1 if help2man or a --help fails.
set -euo pipefail

case ${1:-} in
  -h|--help) awk 'NR > 1 && !/^#/ {exit} NR > 1 {sub(/^# ?/, ""); print}' "$0"; exit 0 ;;
esac
[ $# = 3 ] || { echo "man: usage: scripts/man.sh PROGRAM OUT.1 VERSION" >&2; exit 2; }
prog=$1 out=$2 version=$3
name=$(basename "$prog")
command -v help2man >/dev/null || { echo "man: help2man not found (make deps installs it)" >&2; exit 1; }

# Help text as roff that shows it as it is: backslashes escaped, no line read as a request.
roff() { sed -e 's/\\/\\e/g' -e "s/^\\([.']\\)/\\\\\\&\\1/"; }

dir=$(mktemp -d "${TMPDIR:-/tmp}/stf-man.XXXXXX")
trap 'rm -rf "$dir"' EXIT
inc=$dir/include
"$prog" --help >"$dir/help"
# help2man reads the program's --help; it gets it without the usage lines, which it would
# otherwise repeat at the top of DESCRIPTION ("usage:" is not its "Usage:"): they are the
# SYNOPSIS below. A stand-in of the same name prints that text.
awk 'NR == 1 {next} !body && /^ / {next} !body && /^$/ {body = 1; next} {body = 1; print}' \
  "$dir/help" >"$dir/body"
mkdir "$dir/bin"
printf '#!/bin/sh\ncat "%s"\n' "$dir/body" >"$dir/bin/$name"
chmod +x "$dir/bin/$name"
{
  echo "[SYNOPSIS]"
  # The usage lines: the first line, "usage:" dropped, and the indented lines that continue it.
  echo ".nf"
  awk 'NR == 1 {sub(/^usage: */, ""); print; next} !/^ / {exit} {sub(/^ +/, "    "); print}' \
    "$dir/help" | roff
  echo ".fi"
  case $name in
    stf)
      echo "[SUBCOMMANDS]"
      # Every command its --help lists, in that order.
      for sub in $(awk '/^commands:/ {on = 1; next} on && /^$/ {exit} on && /^  [a-z]/ && !seen[$1]++ {print $1}' "$dir/help"); do
        echo ".SS \"stf $sub\""
        echo ".nf"
        "$prog" "$sub" --help | roff
        echo ".fi"
      done
      see="stf-master (1), stf-worker (1)" ;;
    stf-master) see="stf (1), stf-worker (1)" ;;
    *) see="stf (1), stf-master (1)" ;;
  esac
  echo "[SEE ALSO]"
  echo "$see. The reference is in the project's docs/ folder: cli.md, scenes.md, farm.md."
} >"$inc"
case $name in
  stf) what="render gases modelled by particle systems, and drive a spacetime-farm" ;;
  stf-master) what="the spacetime-farm master: job queue, dynamics, tile scheduler and frame output" ;;
  *) what="a spacetime-farm worker: renders the tiles a master hands out" ;;
esac
help2man --no-info --no-discard-stderr --version-string="$version" --name="$what" \
  --include="$inc" --output="$out.tmp" "$dir/bin/$name"
mv "$out.tmp" "$out"
