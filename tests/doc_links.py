#!/usr/bin/env python3
"""tests/doc_links.py: every relative link in the given Markdown files resolves: the file (or
folder) exists, relative to the linking file, and an anchor (`file.md#heading`, `#heading`)
names a heading of its target, slugged as GitHub does. Links with a scheme (http:, mailto:)
are left alone. Prints "N links checked" and one line per broken link; exit 1 if any.
Run by tests/e2e_docs.sh.

usage: tests/doc_links.py FILE.md...
"""
import os
import re
import sys

LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^\s*```")


def strip_code(text):
    """The text without fenced code blocks and inline code spans, where brackets are not links."""
    out, fenced = [], False
    for line in text.split("\n"):
        if FENCE.match(line):
            fenced = not fenced
            out.append("")
            continue
        out.append("" if fenced else re.sub(r"`[^`]*`", "", line))
    return "\n".join(out)


def slug(heading):
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    h = re.sub(r"`", "", heading.strip().lower())
    h = re.sub(r"[^\w\- ]", "", h)
    return h.replace(" ", "-")


def anchors(path, cache={}):
    if path not in cache:
        names, seen = set(), {}
        with open(path, encoding="utf-8") as f:
            for line in strip_code(f.read()).split("\n"):
                m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
                if not m:
                    continue
                s = slug(m.group(1))
                n = seen.get(s, 0)
                seen[s] = n + 1
                names.add(s if n == 0 else f"{s}-{n}")
        cache[path] = names
    return cache[path]


def main():
    if len(sys.argv) < 2:
        print("usage: tests/doc_links.py FILE.md...", file=sys.stderr)
        return 2
    bad, n = [], 0
    for doc in sys.argv[1:]:
        with open(doc, encoding="utf-8") as f:
            text = strip_code(f.read())
        for m in LINK.finditer(text):
            target = m.group(1)
            if re.match(r"^[a-z][a-z0-9+.-]*:", target):
                continue
            n += 1
            path, _, frag = target.partition("#")
            full = os.path.normpath(os.path.join(os.path.dirname(doc), path)) if path else doc
            if not os.path.exists(full):
                bad.append(f"{doc}: {target}: no such file {full}")
            elif frag and full.endswith(".md") and frag not in anchors(full):
                bad.append(f"{doc}: {target}: no heading #{frag} in {full}")
    print(f"{n} links checked")
    for b in bad:
        print(b)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
