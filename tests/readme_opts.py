#!/usr/bin/env python3
"""tests/readme_opts.py: every option the README and docs/ name must be in a --help text (run by
tests/e2e_help.sh, which saves each program's --help as HELPDIR/help_NAME.txt, NAME being e.g.
"stf_submit", "stf-master", "local-farm.sh").

An option on a command line of a code block, or in an inline code span after a program name
(`bin/stf submit ... --wait`, `stf-master --http ...`, or a span that starts with a subcommand:
`submit --check`), must be in that program's --help. Any other option in the text (prose,
quoted messages) must be in some program's --help. Options of other tools (sbatch, srun, curl,
...) are left out. Prints "N checked" and one line per option not found; exit 1 if any.

usage: tests/readme_opts.py HELPDIR FILE.md...   (e.g. README.md docs/*.md)
"""
import os
import re
import sys

SUBS = "render|particles|scene|keygen|submit|status|wait|cancel|workers|logs|pause|resume|priority|requeue"
STUDY = "render|compare|flicker|mean|grid|eq3|dyn"
EXTERNAL = ("sbatch", "srun", "curl", "idiff", "oiiotool", "iinfo", "chromium", "make", "git",
            "hyperfine", "perf", "taskset", "ssh", "timeout", "python3", "workers.sbatch",
            "apt-get", "valgrind", "docker", "blender")
# A program name: ours (bin/ or scripts/ optional) or another tool's.
PROG = re.compile(
    r"(?<![\w./-])(?:\./)?(?:bin/|scripts/)?"
    r"(?P<prog>stf-master|stf-worker|stf-study|local-farm\.sh|study\.sh|demo\.sh|bench\.sh|"
    r"workers-ssh\.sh|docs-images\.sh|stf|" + "|".join(re.escape(e) for e in EXTERNAL) + r")"
    r"(?![\w-])(?:\s+(?P<sub>[a-z0-9]+))?")
# sbatch's options, which the README names in prose about scripts/workers.sbatch.
EXTERNAL_OPTS = {"--cpus-per-task", "--exclusive", "--export", "--ntasks-per-node", "--nodes",
                 "--mem", "--mem-per-cpu", "--oversubscribe", "--time"}
OPT = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")
BARE_SUB = re.compile(r"^\s*(" + SUBS + r")\b")


def prog_name(m):
    """The help file's NAME for a program match, or None for another tool's."""
    prog, sub = m.group("prog"), m.group("sub")
    if prog in EXTERNAL:
        return None
    if prog == "stf":
        return "stf_" + sub if sub and re.fullmatch(SUBS, sub) else "stf"
    if prog == "stf-study":
        return "stf-study_" + sub if sub and re.fullmatch(STUDY, sub) else "stf-study"
    return prog


def scan(text, start_prog, out):
    """Appends (program or "" for any, option) for each option in text, the program being the
    last one named before it in text (or start_prog). Returns the last program named."""
    events = [(m.start(), "p", m) for m in PROG.finditer(text)]
    events += [(m.start(), "o", m) for m in OPT.finditer(text)]
    prog = start_prog
    for _, kind, m in sorted(events, key=lambda e: e[0]):
        if kind == "p":
            prog = prog_name(m)
            if prog is None:
                prog = "-"  # another tool: its options are not ours
        elif prog != "-":
            out.append((prog or "", m.group(0)))
    return prog


def main():
    if len(sys.argv) < 3:
        print("usage: tests/readme_opts.py HELPDIR FILE.md...", file=sys.stderr)
        return 2
    helpdir, docs = sys.argv[1], sys.argv[2:]
    helps = {}
    for f in os.listdir(helpdir):
        if f.startswith("help_") and f.endswith(".txt"):
            with open(os.path.join(helpdir, f), encoding="utf-8") as h:
                helps[f[5:-4]] = h.read()
    found = []
    for doc in docs:
        with open(doc, encoding="utf-8") as f:
            scan_doc(f.read().split("\n"), found)
    return report(found, helps)


def scan_doc(lines, found):
    """Appends to found (program, option) for every option in one Markdown file's lines."""
    i = 0
    while i < len(lines):
        if lines[i].startswith("```"):
            # A code block: each command line, its continuation lines (indented, or after a
            # backslash) going with it.
            i += 1
            prog = ""
            cont = False
            while i < len(lines) and not lines[i].startswith("```"):
                line = lines[i]
                if not (cont or line[:1].isspace()):
                    prog = ""
                prog = scan(line.split("#")[0] if " # " in line else line, prog, found)
                cont = line.rstrip().endswith("\\")
                i += 1
            i += 1
            continue
        # A paragraph of prose: its code spans, then the text outside them.
        para = []
        while i < len(lines) and lines[i].strip() and not lines[i].startswith("```"):
            para.append(lines[i])
            i += 1
        if not para:
            i += 1
            continue
        text = " ".join(para)
        parts = text.split("`")
        for k, part in enumerate(parts):
            if k % 2 == 1:  # inside a code span
                m = BARE_SUB.match(part)
                scan(part, "stf_" + m.group(1) if m else "", found)
            else:
                scan(part, "", found)


def report(found, helps):
    """Prints the count and each option not in the --help it belongs to; 1 if any."""
    word = lambda o: re.compile(r"(^|[^a-z-])" + re.escape(o) + r"([^a-z0-9-]|$)", re.M)
    missing = []
    for prog, opt in found:
        if prog:
            h = helps.get(prog)
            if h is None:
                missing.append(f"{prog}: no --help text saved (for {opt})")
            elif not word(opt).search(h):
                missing.append(f"{prog}: {opt} is not in its --help")
        elif opt not in EXTERNAL_OPTS and not any(word(opt).search(h) for h in helps.values()):
            missing.append(f"{opt}: in no program's --help")
    print(f"{len(found)} checked")
    for m in sorted(set(missing)):
        print(m)
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main())
