#!/usr/bin/env bash
# tests/e2e_help.sh: every program and subcommand answers --help (and -h) with exit 0 on stdout,
# and its text names every option its parser accepts: the option literals ("--x") are taken
# from the parsing functions' source, so a new option without help fails here. Then each option
# the README shows on a command line must be in that program's --help.
set -u
cd "$(dirname "$0")/.." || exit 1
for p in bin/stf bin/stf-master bin/stf-worker bin/stf-study; do
  [ -x "$p" ] || { echo "e2e_help: $p not built"; exit 1; }
done
. tests/lib_e2e.sh

# opts FILE FUNCTION...: the "--option" literals in the bodies of these C functions; for
# FUNCTION "script", the options a shell script's case patterns match.
opts() {
  local file=$1 fn
  shift
  if [ "$1" = script ]; then  # a shell script: the patterns of its case statements
    grep -E '^[[:space:]]*--[a-z][a-z0-9=*|-]*\)' "$file" | sed 's/^[[:space:]]*//; s/).*//' | tr '|' '\n' |
      grep -oE -- '^--[a-z][a-z0-9-]*' | sort -u
    return
  fi
  for fn in "$@"; do
    awk -v fn="$fn" '
      $0 ~ "^(static )?int " fn "\\(" { on = 1 }
      on { print }
      on && /^}/ { on = 0 }' "$file"
  done | grep -o '"--[a-z][a-z0-9-]*' | tr -d '"' | sort -u
}

# help_case NAME "COMMAND..." FILE:FUNCTION...
help_case() {
  local name=$1 cmd=$2 spec file fn o missing="" n=0
  shift 2
  # shellcheck disable=SC2086  # the command is words on purpose
  timeout 10 $cmd --help >"$tmp/help.out" 2>"$tmp/help.err"
  check "$name --help exits 0" 0 $?
  check "$name --help writes nothing on stderr" "" "$(cat "$tmp/help.err")"
  # shellcheck disable=SC2086
  timeout 10 $cmd -h >"$tmp/h.out" 2>/dev/null
  check "$name -h is --help" 0 "$(cmp -s "$tmp/help.out" "$tmp/h.out"; echo $?)"
  for spec in "$@"; do
    file=${spec%%:*}
    fn=${spec#*:}
    for o in $(opts "$file" "$fn"); do
      n=$((n + 1))
      grep -q -- "$o\\b" "$tmp/help.out" || missing="$missing $o"
    done
  done
  check "$name --help names every option it parses ($n found in the source)" "" "$missing"
  [ "$n" -gt 0 ] || { echo "FAIL $name: no options found in the source"; fail=1; }
  cp "$tmp/help.out" "$tmp/help_${name// /_}.txt"
}

main=master/stf_main.c
cli=master/cli.c
client=master/client.c
help_case "stf" "bin/stf" "$main:main"
help_case "stf render" "bin/stf render" "$main:s_cmd_render" "$cli:cli_scene_arg"
help_case "stf particles" "bin/stf particles" "$main:s_cmd_particles" "$cli:cli_scene_arg"
help_case "stf scene" "bin/stf scene" "$main:s_cmd_scene" "$cli:cli_scene_arg"
help_case "stf keygen" "bin/stf keygen" "$main:s_cmd_keygen"
help_case "stf submit" "bin/stf submit" "$client:s_cmd_submit" "$client:s_common_arg" "$cli:cli_scene_arg"
for c in status wait cancel workers logs; do
  help_case "stf $c" "bin/stf $c" "$client:s_cmd_$c" "$client:s_common_arg"
done
help_case "stf-master" "bin/stf-master" "master/stf_master_main.c:main"
help_case "stf-worker" "bin/stf-worker" "worker/stf_worker_main.c:s_parse"
help_case "stf-study" "bin/stf-study" "tests/study_main.c:main"
for c in render compare flicker mean grid eq3 dyn; do
  help_case "stf-study $c" "bin/stf-study $c" "tests/study_main.c:s_cmd_$c" \
    "tests/study_main.c:s_render_job" "tests/study_main.c:s_scene_args"
done
help_case "local-farm.sh" "scripts/local-farm.sh" "scripts/local-farm.sh:script"

# The README's command lines: each option shown after "bin/stf CMD", "bin/stf-master",
# "bin/stf-worker" or "local-farm.sh"
# must be in that program's --help.
readme_missing=""
readme_n=0
while IFS= read -r line; do
  prog=""
  case $line in
    *bin/stf-master\ *) prog="stf-master" ;;
    *bin/stf-worker\ *) prog="stf-worker" ;;
    *local-farm.sh\ *) prog="local-farm.sh" ;;
    *bin/stf\ render*|*bin/stf\ particles*|*bin/stf\ scene*|*bin/stf\ keygen*|*bin/stf\ submit*|\
    *bin/stf\ status*|*bin/stf\ wait*|*bin/stf\ cancel*|*bin/stf\ workers*|*bin/stf\ logs*)
      prog="stf $(sed -E 's/.*bin\/stf (render|particles|scene|keygen|submit|status|wait|cancel|workers|logs).*/\1/' <<<"$line")" ;;
  esac
  [ -n "$prog" ] || continue
  f="$tmp/help_${prog// /_}.txt"
  for o in $(grep -o -- '--[a-z][a-z0-9-]*' <<<"${line#*"${prog#stf }"}" | sort -u); do
    readme_n=$((readme_n + 1))
    grep -q -- "$o\\b" "$f" || readme_missing="$readme_missing $prog:$o"
  done
done < README.md
check "README: every option on a command line is in that program's --help ($readme_n checked)" \
  "" "$readme_missing"
[ "$readme_n" -gt 20 ] || { echo "FAIL README: only $readme_n options found"; fail=1; }

# What the issue found out of step: the sbatch line, the exit codes, the tile limit, the
# worker's usage. Each is checked against the code's behaviour, not only its text.
check "README: sbatch keeps the environment (--export=ALL,...)" 0 \
  "$(grep -c -- '--export=STF_MASTER=tcp' README.md scripts/workers.sbatch | awk -F: '{s += $2} END {print s}')"
grep -q -- '--export=ALL,STF_MASTER=' README.md && grep -q -- '--export=ALL,STF_MASTER=' scripts/workers.sbatch
check "README and workers.sbatch: --export=ALL,STF_MASTER=..." 0 $?
grep -q 'a cancel the master refused' "$tmp/help_stf.txt" && grep -q 'a submit the master' "$tmp/help_stf.txt"
check "stf --help: exit codes include the refused cancel (1) and submit (2)" 0 $?
limit=$(sed -n 's/^#define PROTO_MAX_TILE_EDGE \([0-9]*\).*/\1/p' protocol/proto.h)
for p in "stf render" stf-master; do
  grep -q -- "--tile N .*1\.\.$limit" "$tmp/help_${p// /_}.txt"
  check "$p --help: --tile 1..$limit" 0 $?
done
timeout 10 bin/stf render --tile $((limit + 1)) --frames 1 --out "$tmp/x.png" 2>/dev/null
check "stf render --tile $((limit + 1)): exit 2" 2 $?
timeout 10 bin/stf-master --tile $((limit + 1)) --bind "ipc://$tmp/m.sock" --state :memory: 2>/dev/null
check "stf-master --tile $((limit + 1)): exit 2" 2 $?
grep -q '^usage: stf-worker \[--connect EP\]' "$tmp/help_stf-worker.txt" &&
  grep -q -- '--connect EP .*(default tcp://127.0.0.1:5555)' "$tmp/help_stf-worker.txt"
check "stf-worker --help: --connect is optional, with its default" 0 $?

[ $fail = 0 ] && echo "e2e_help: all passed"
exit $fail
