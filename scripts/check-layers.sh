#!/usr/bin/env bash
# check-layers.sh: enforces the layers common <- protocol <- worker <- master. Fails on a quoted
# include that does not name its folder or that points up a layer, on a layer's library that
# uses a symbol a higher layer defines, and on a program that links a symbol from a layer it
# must not (make check-layers passes LIBS, PROGS and BIN).
#   LIBS="common=build/release/libcommon.a ..."   PROGS="stf-worker=worker+protocol+common ..."
# A program must not link a layer its PROGS entry leaves out, nor, whatever the Makefile's
# LAYERS_x say, a layer FORBIDDEN names for it: a worker runs no dynamics and a master traces
# no ray, so that a LAYERS_x edit that makes such a link build still fails here.
set -u
export LC_ALL=C     # sort, comm and join agree on one order
cd "$(dirname "$0")/.."
LAYERS="common protocol worker master"
FORBIDDEN="stf-worker=master stf-master=worker"
rank() { local i=0; for l in $LAYERS; do [ "$l" = "$1" ] && { echo $i; return; }; i=$((i+1)); done; echo -1; }
bad=0

# 1. Includes. tests/ may include any layer; the layers only their own or lower ones.
for dir in $LAYERS; do
  own=$(rank "$dir")
  for f in "$dir"/*.c "$dir"/*.h "$dir"/*.cpp; do
    [ -f "$f" ] || continue
    while IFS=: read -r line inc; do
      case "$inc" in
        */*) ;;
        *) echo "check-layers: $f:$line: include \"$inc\" does not name its folder"; bad=1; continue;;
      esac
      r=$(rank "${inc%%/*}")
      if [ "$r" -lt 0 ]; then
        echo "check-layers: $f:$line: include \"$inc\" is in no layer"; bad=1
      elif [ "$r" -gt "$own" ]; then
        echo "check-layers: $f:$line: include \"$inc\" points up from $dir to ${inc%%/*}"; bad=1
      fi
    done < <(grep -n '^[[:space:]]*#[[:space:]]*include[[:space:]]*"' "$f" |
             sed 's/^\([0-9]*\):[^"]*"\([^"]*\)".*/\1:\2/')
  done
done

# 2. Links: no layer's library may use a symbol that a higher layer's defines (a call up that
# no include shows: a declaration written in place), and no global symbol of a forbidden
# layer's library may be defined in a program.
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
for kv in ${LIBS:?LIBS not set}; do
  layer=${kv%%=*}; lib=${kv#*=}
  [ -f "$lib" ] || { echo "check-layers: $lib missing"; exit 1; }
  nm -g --defined-only "$lib" 2>/dev/null | awk 'NF==3 && $2 ~ /[TDBR]/ {print $3}' | sort -u > "$tmp/$layer"
  [ -s "$tmp/$layer" ] || { echo "check-layers: $lib defines no symbols"; exit 1; }
done
for kv in $LIBS; do
  layer=${kv%%=*}; lib=${kv#*=}; own=$(rank "$layer")
  # "LIB:OBJECT: U SYMBOL" for each use, as OBJECT SYMBOL
  nm -A -u "$lib" 2>/dev/null | awk '{o = $1; sub(/:$/, "", o); sub(/^.*:/, "", o); print o, $NF}' |
    sort -k2,2 > "$tmp/uses"
  for up in $LAYERS; do
    [ "$(rank "$up")" -gt "$own" ] || continue
    [ -f "$tmp/$up" ] || continue
    hits=$(join -1 2 -2 1 -o 1.1,0 "$tmp/uses" "$tmp/$up" | sort -u | awk '{printf "%s%s (%s)", (NR > 1 ? ", " : ""), $2, $1}')
    if [ -n "$hits" ]; then
      echo "check-layers: $lib ($layer) uses the $up layer above it: $(echo "$hits" | cut -c1-200)"
      bad=1
    fi
  done
done
for kv in ${PROGS:?PROGS not set}; do
  prog=${kv%%=*}; allowed=" ${kv#*=} "; allowed=${allowed//+/ }
  forbidden=" "
  for f in $FORBIDDEN; do [ "${f%%=*}" = "$prog" ] && forbidden="$forbidden${f#*=} "; done
  bin="${BIN:-bin}/$prog"
  [ -x "$bin" ] || { echo "check-layers: $bin missing"; exit 1; }
  nm --defined-only "$bin" | awk 'NF==3 {print $3}' | sort -u > "$tmp/prog"
  for layer in $LAYERS; do
    case "$forbidden" in
      *" $layer "*)
        case "$allowed" in *" $layer "*)
          echo "check-layers: LAYERS_$prog lists the $layer layer, which $prog must never link"
          bad=1;;
        esac;;
      *) case "$allowed" in *" $layer "*) continue;; esac;;
    esac
    hits=$(comm -12 "$tmp/prog" "$tmp/$layer")
    if [ -n "$hits" ]; then
      echo "check-layers: $bin links the $layer layer, which it must not: $(echo $hits | cut -c1-200)"
      bad=1
    fi
  done
done
[ $bad = 0 ] && echo "check-layers: includes and links follow common <- protocol <- worker <- master"
exit $bad
