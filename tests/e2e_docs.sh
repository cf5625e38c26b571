#!/usr/bin/env bash
# tests/e2e_docs.sh: the README and docs/ hold together: every relative link in them resolves
# (file and heading, tests/doc_links.py), and the checker itself refuses a planted broken link
# and a planted missing heading; the README stays a ten-minute read (at most 25,000 characters);
# its package tables name exactly the packages make deps and make test-deps install.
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
# The README's two package tables (after "## Dependencies": what make deps installs, then what
# make test-deps adds) name exactly the Makefile's DEB_PKGS and TEST_PKGS, so that a package a
# test needs cannot be installed here by hand and missed on a fresh machine without a row that
# says why.
pkgs() { make --no-print-directory -s -f Makefile -f - "print-$1" <<<'print-%: ; @echo $($*)'; }
python3 - "$(pkgs DEB_PKGS)" "$(pkgs TEST_PKGS)" >"$tmp/pkgs.out" <<'PY'
import re, sys
lines = open("README.md", encoding="utf-8").read().split("\n")
start = next(i for i, l in enumerate(lines) if l.startswith("## Dependencies"))
tables, cur = [], None
for l in lines[start + 1:]:
    if l.startswith("## "):
        break
    if l.startswith("|"):
        if cur is None:
            cur = []
            tables.append(cur)
        cells = l.split("|")
        if len(cells) > 2 and not set(cells[1].strip()) <= set("- "):
            cur += re.findall(r"`([^`]+)`", cells[1])
    else:
        cur = None
bad = 0
for name, want, got in (("make deps", sys.argv[1], tables[0] if tables else []),
                        ("make test-deps", sys.argv[2], tables[1] if len(tables) > 1 else [])):
    want, got = set(want.split()), set(got)
    for p in sorted(want - got):
        print("%s installs %s, which its README table does not list" % (name, p)); bad = 1
    for p in sorted(got - want):
        print("the README's %s table lists %s, which the Makefile does not install" % (name, p)); bad = 1
sys.exit(bad)
PY
check "the README's package tables list exactly make deps' and make test-deps' packages" 0 $?
cat "$tmp/pkgs.out"
chars=$(python3 -c 'import sys; print(len(open("README.md", encoding="utf-8").read()))')
[ "$chars" -le 25000 ]
check "README.md is at most 25,000 characters ($chars)" 0 $?
exit $fail
