"""Puts each results table where the docs quote it.

A quoted table sits between two comments naming its file:

    <!-- results: data/study/results/pqn-ship/table.md -->
    | ... the file's first table ... |
    <!-- end results -->

`python3 data/study/sync_tables.py` rewrites every such block in README.md and docs/*.md with the
first table (its `|` lines) of the named file; `--check` changes nothing and exits 1 naming each
block that differs (`tests/it/docs_tables.rs` checks the same). data/study/ship.py runs it after
writing its tables.
"""
import glob
import re
import sys

BLOCK = re.compile(r"(<!-- results: (\S+) -->\n)(.*?)(<!-- end results -->)", re.S)


def first_table(path):
    rows, started = [], False
    for line in open(path):
        if line.startswith("|"):
            rows.append(line if line.endswith("\n") else line + "\n")
            started = True
        elif started:
            break
    if not rows:
        sys.exit(f"{path}: no table")
    return "".join(rows)


def main():
    check = "--check" in sys.argv[1:]
    stale = []
    for doc in ["README.md"] + sorted(glob.glob("docs/*.md")):
        text = open(doc).read()

        def put(m):
            table = first_table(m.group(2))
            if m.group(3) != table:
                stale.append(f"{doc}: the table of {m.group(2)}")
            return m.group(1) + table + m.group(4)

        new = BLOCK.sub(put, text)
        if not check and new != text:
            open(doc, "w").write(new)
    for s in stale:
        print(("differs: " if check else "updated: ") + s)
    sys.exit(1 if check and stale else 0)


if __name__ == "__main__":
    main()
