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
      $0 ~ "^[a-z].*[ *]" fn "\\(" && $0 !~ /;[[:space:]]*$/ { on = 1 }
      on { print }
      on && /^}/ { on = 0 }' "$file"
  done | grep -oE '"(--[a-z][a-z0-9-]*|-[a-gi-z]")' | tr -d '"' | sort -u  # -h: checked below
}

# help_case NAME "COMMAND..." FILE:FUNCTION...
covered=" "  # every FILE:FUNCTION some help_case scanned
help_case() {
  local name=$1 cmd=$2 spec file fn o missing="" n=0
  shift 2
  covered="$covered$* "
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
      grep -qE -- "(^|[^a-z-])$o([^a-z0-9-]|\$)" "$tmp/help.out" || missing="$missing $o"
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
help_case "stf render" "bin/stf render" "$main:s_cmd_render" "$cli:cli_scene_arg" "$cli:cli_target_error_arg"
help_case "stf particles" "bin/stf particles" "$main:s_cmd_particles" "$cli:cli_scene_arg"
help_case "stf scene" "bin/stf scene" "$main:s_cmd_scene" "$cli:cli_scene_arg"
help_case "stf keygen" "bin/stf keygen" "$main:s_cmd_keygen"
help_case "stf submit" "bin/stf submit" "$client:s_cmd_submit" "$client:s_common_arg" "$cli:cli_scene_arg" \
  "$cli:cli_target_error_arg"
help_case "stf status" "bin/stf status" "$client:s_cmd_status" "$client:s_common_arg" \
  "$client:s_status_arg"
for c in wait cancel workers logs pause resume priority; do
  help_case "stf $c" "bin/stf $c" "$client:s_cmd_$c" "$client:s_common_arg"
done
help_case "stf requeue" "bin/stf requeue" "$client:s_control" "$client:s_common_arg"
help_case "stf-master" "bin/stf-master" "master/stf_master_main.c:main"
help_case "stf-worker" "bin/stf-worker" "worker/stf_worker_main.c:s_parse"
help_case "stf-study" "bin/stf-study" "tests/study_main.c:main"
for c in render compare flicker mean grid eq3 dyn; do
  help_case "stf-study $c" "bin/stf-study $c" "tests/study_main.c:s_cmd_$c" \
    "tests/study_main.c:s_render_job" "tests/study_main.c:s_scene_args"
done
help_case "local-farm.sh" "scripts/local-farm.sh" "scripts/local-farm.sh:script"

# The usage synopsis (the first line and the indented lines that continue it: the man page's
# SYNOPSIS, scripts/man.sh) names every option of the option list (its lines "  --x"), unless
# it says "[options]" for them; stf's own lists every command it runs (from the source), each
# with its own usage, and each is in `man stf`.
synopsis_case() {  # synopsis_case NAME
  local f="$tmp/help_${1// /_}.txt" usage o missing=""
  usage=$(awk 'NR == 1 {print; next} !/^ / {exit} {print}' "$f")
  case $usage in *"[options]"*) return ;; esac
  for o in $(grep -oE -- '^  --[a-z][a-z0-9-]*' "$f" | sed 's/^ *//' | sort -u); do
    [ "$o" = --help ] && continue
    grep -qE -- "(^|[^a-z-])$o([^a-z0-9-]|\$)" <<<"$usage" || missing="$missing $o"
  done
  check "$1 --help: its usage synopsis names every option it lists" "" "$missing"
}
synopsis_case stf-master
synopsis_case stf-worker
cmds=$( (sed -n 's/.*strcmp(cmd, "\([a-z]*\)") == 0) return.*/\1/p' "$main"
         awk '/^} s_commands\[\] = {/ {on = 1; next} on && /^};/ {exit} on' "$client" |
           grep -oE '\{"[a-z]+"' | tr -d '{"') | sort -u | xargs)
[ "$(wc -w <<<"$cmds")" -ge 14 ] || { echo "FAIL stf: only these commands found in the source: $cmds"; fail=1; }
listed=$(awk '/^commands:/ {on = 1; next} on && /^$/ {exit} on && /^  [a-z]/ {print $1}' \
  "$tmp/help_stf.txt" | sort -u | xargs)
check "stf --help: its commands are the ones it runs" "$cmds" "$listed"
for c in $cmds; do synopsis_case "stf $c"; done
# ... and each command's summary there (its lines, with the paragraph of options every farm
# command takes) names every option of the command's own --help.
common=$(awk '/^commands:/ {on = 1} on && /^$/ {p = 1; next} p && /^exit codes:/ {exit} p' "$tmp/help_stf.txt")
missing=""
for c in $cmds; do
  summary=$(awk -v c="$c" '/^commands:/ {on = 1; next} on && /^$/ {exit}
    on && /^  [a-z]/ {cur = $1} on && cur == c' "$tmp/help_stf.txt")
  for o in $(grep -oE -- '^  --[a-z][a-z0-9-]*' "$tmp/help_stf_$c.txt" | sed 's/^ *//' | sort -u); do
    [ "$o" = --help ] && continue
    grep -qE -- "(^|[^a-z-])$o([^a-z0-9-]|\$)" <<<"$summary"$'\n'"$common" || missing="$missing $c:$o"
  done
done
check "stf --help: each command's summary names every option of its own --help" "" "$missing"
if command -v help2man >/dev/null; then
  for p in stf stf-master stf-worker; do
    scripts/man.sh "bin/$p" "$tmp/$p.1" test >/dev/null 2>&1
    check "man.sh $p: exit 0" 0 $?
    check "man $p: the DESCRIPTION does not repeat the usage lines" 0 \
      "$(awk '/^\.SH DESCRIPTION/ {on = 1; next} /^\.SH/ {on = 0} on' "$tmp/$p.1" | grep -ci 'usage:')"
  done
  missing=""
  for c in $cmds; do grep -q "^\.SS \"stf $c\"$" "$tmp/stf.1" || missing="$missing $c"; done
  check "man stf: a SUBCOMMANDS section for every command" "" "$missing"
else
  echo "FAIL help2man not installed (make deps)"; fail=1
fi

# Every function that compares an argument with an option literal is one of those scanned
# above, so an option parsed in a new function cannot escape the check. client_run only looks
# for --json to choose the error format; s_common_arg parses it.
unscanned=""
for file in "$main" "$cli" "$client" master/stf_master_main.c worker/stf_worker_main.c \
            tests/study_main.c; do
  for fn in $(awk '
      /^[a-z].*[ *][a-z_0-9]+\(/ && !/;[[:space:]]*$/ {
        match($0, /[a-z_0-9]+\(/); fn = substr($0, RSTART, RLENGTH - 1) }
      /^}/ { fn = "" }
      fn != "" && /str(n)?cmp\([^"]*"-/ { print fn }' "$file" | sort -u); do
    [ "$file:$fn" = "$client:client_run" ] && continue
    case $covered in *" $file:$fn "*) ;; *) unscanned="$unscanned $file:$fn" ;; esac
  done
done
check "every function that parses an option is scanned against a --help" "" "$unscanned"

# The other scripts: --help (and -h) prints their usage on stdout and starts nothing; an
# unknown argument exits 2. (bench.sh, bench-fanout.sh and docs-images.sh would otherwise run for
# minutes.)
for sc in study.sh demo.sh bench.sh bench-fanout.sh workers-ssh.sh docs-images.sh; do
  timeout 10 "scripts/$sc" --help >"$tmp/help_$sc.txt" 2>"$tmp/sc.err"
  check "$sc --help exits 0" 0 $?
  check "$sc --help writes nothing on stderr" "" "$(cat "$tmp/sc.err")"
  grep -q "usage: .*$sc" "$tmp/help_$sc.txt"
  check "$sc --help shows its usage" 0 $?
  check "$sc --help is text, not the script's comments" 0 "$(grep -c '^#' "$tmp/help_$sc.txt")"
  # the whole header comment, however long it grows: its last line too
  last=$(awk 'NR > 1 && !/^#/ {exit} NR > 1 {l = $0} END {sub(/^# ?/, "", l); print l}' "scripts/$sc")
  check "$sc --help ends with its header's last line" "$last" "$(tail -n 1 "$tmp/help_$sc.txt")"
  timeout 10 "scripts/$sc" -h 2>/dev/null | cmp -s - "$tmp/help_$sc.txt"
  check "$sc -h is --help" 0 $?
  missing=""
  for o in $(opts "scripts/$sc" script); do
    grep -qE -- "(^|[^a-z-])$o([^a-z0-9-]|\$)" "$tmp/help_$sc.txt" || missing="$missing $o"
  done
  check "$sc --help names every option it parses" "" "$missing"
done
for sc in study.sh demo.sh bench.sh bench-fanout.sh docs-images.sh; do
  timeout 10 "scripts/$sc" --no-such-option >/dev/null 2>&1
  check "$sc --no-such-option exits 2" 2 $?
done

# The README and docs/: every option they name is in a --help, and on a command line (or a code
# span after a program's name) in that program's own.
python3 tests/readme_opts.py "$tmp" README.md docs/*.md >"$tmp/readme.out"
check "README and docs/: every option they name is in the --help it belongs to" 0 $?
readme_n=$(sed -n 's/^\([0-9]*\) checked$/\1/p' "$tmp/readme.out")
[ "${readme_n:-0}" -gt 100 ] || { echo "FAIL README: only ${readme_n:-0} options found"; fail=1; }
grep -v ' checked$' "$tmp/readme.out"

# What the issue found out of step: the sbatch line, the exit codes, the tile limit, the
# worker's usage. Each is checked against the code's behaviour, not only its text.
check "docs: sbatch keeps the environment (--export=ALL,...)" 0 \
  "$(grep -c -- '--export=STF_MASTER=tcp' README.md docs/*.md scripts/workers.sbatch | awk -F: '{s += $2} END {print s}')"
grep -q -- '--export=ALL,STF_MASTER=' docs/farm.md && grep -q -- '--export=ALL,STF_MASTER=' scripts/workers.sbatch
check "docs/farm.md and workers.sbatch: --export=ALL,STF_MASTER=..." 0 $?
readme_codes=$(sed -n '/^| code | meaning |/,/^$/s/^| \([0-9]\) |.*/\1/p' docs/cli.md | xargs)
help_codes=$(sed -n '/^exit codes:/,/^$/s/^  \([0-9]\)  .*/\1/p' "$tmp/help_stf.txt" | xargs)
check "stf --help lists exit codes 0..7" "0 1 2 3 4 5 6 7" "$help_codes"
check "docs/cli.md's exit-code table has the same codes" "$help_codes" "$readme_codes"
grep -q 'a cancel the master refused' "$tmp/help_stf.txt" && grep -q 'a submit the master' "$tmp/help_stf.txt"
check "stf --help: exit codes include the refused cancel (1) and submit (2)" 0 $?
limit=$(sed -n 's/^#define PROTO_MAX_TILE_EDGE \([0-9]*\).*/\1/p' protocol/proto.h)
for p in "stf render" stf-master; do
  grep -q -- "--tile N .*1\.\.$limit" "$tmp/help_${p// /_}.txt"
  check "$p --help: --tile 1..$limit" 0 $?
done
timeout 10 bin/stf render --tile $((limit + 1)) --frames 1 --out "$tmp/x.png" 2>"$tmp/t1.err"
check "stf render --tile $((limit + 1)): exit 2" 2 $?
timeout 10 bin/stf-master --tile $((limit + 1)) --bind "ipc://$tmp/m.sock" --state :memory: 2>"$tmp/t2.err"
check "stf-master --tile $((limit + 1)): exit 2" 2 $?
for e in t1 t2; do
  grep -qE -- "error: (render: )?--tile $((limit + 1)): out of range, expected an integer in 1\.\.$limit" "$tmp/$e.err"
  check "$e: the error says out of range and names the range 1..$limit" 0 $?
done
# An option given without its value says so, in every program (not "unknown option").
for c in "stf render --out" "stf render --tile" "stf particles --out" "stf submit --out" \
         "stf submit --priority" "stf status --state" "stf render --frames" "stf-worker --connect"; do
  # shellcheck disable=SC2086
  timeout 10 bin/$c 2>"$tmp/nv.err"
  check "$c (no value): exit 2, 'needs a value'" "2 1" "$? $(grep -c -- "${c##* } needs a value" "$tmp/nv.err")"
done
timeout 10 bin/stf-master --bind 2>"$tmp/t3.err"
check "stf-master --bind without its value: exit 2, says so" "2 1" "$? $(grep -c -- 'error: --bind needs a value' "$tmp/t3.err")"
grep -q '^usage: stf-worker \[--connect EP\]' "$tmp/help_stf-worker.txt" &&
  grep -q -- '--connect EP .*(default tcp://127.0.0.1:5555)' "$tmp/help_stf-worker.txt"
check "stf-worker --help: --connect is optional, with its default" 0 $?

[ $fail = 0 ] && echo "e2e_help: all passed"
exit $fail
