#!/usr/bin/env bash
# tests/e2e_docs.sh: the README and docs/ hold together: every relative link in them resolves
# (file and heading, tests/doc_links.py), and the checker itself refuses a planted broken link
# and a planted missing heading; the README stays a ten-minute read (at most 25,000 characters).
set -u
cd "$(dirname "$0")/.." || exit 1
. tests/lib_e2e.sh
python3 tests/doc_links.py README.md docs/*.md >"$tmp/links.out"
check "every relative link in README.md and docs/ resolves" 0 $?
grep -v ' checked$' "$tmp/links.out"
n=$(sed -n 's/^\([0-9]*\) links checked$/\1/p' "$tmp/links.out")
[ "${n:-0}" -ge 10 ] || { echo "FAIL only ${n:-0} links found"; fail=1; }
mkdir -p "$tmp/d/docs"
printf '# A\n\nsee [b](docs/b.md) and [c](docs/c.md#nowhere)\n' >"$tmp/d/README.md"
printf '# C\n\n## Somewhere\n' >"$tmp/d/docs/c.md"
python3 tests/doc_links.py "$tmp/d/README.md" >"$tmp/bad.out"
check "a planted broken link fails the check" 1 $?
check "both planted faults are named" 2 "$(grep -c -E 'no such file|no heading #nowhere' "$tmp/bad.out")"
chars=$(python3 -c 'import sys; print(len(open("README.md", encoding="utf-8").read()))')
[ "$chars" -le 25000 ]
check "README.md is at most 25,000 characters ($chars)" 0 $?
exit $fail
