#!/usr/bin/env python3
"""One-seed screens of DQN cells: each run's validation curve side by side, to choose which cells
earn their three seeds (docs/study.md, "Levers on the wide DQN"). A screen is not a result: each
row is one seed (named in its command), and a cell the docs conclude on has its three-seed table
beside it.

    data/study/retune/screen_table.py OUT [RUN_FOLDER ...]

Each RUN_FOLDER's command (its log.txt's `started` line) and validation.csv are copied to
OUT/<folder name>/ (command.txt, validation.csv); then OUT/table.md is written from every run
kept in OUT, so the table is rebuilt from the committed copies alone. A run stopped before its
budget shows the checks it made.
"""
import csv
import os
import shutil
import sys


def keep(out, run):
    name = os.path.basename(os.path.normpath(run))
    dest = os.path.join(out, name)
    os.makedirs(dest, exist_ok=True)
    with open(os.path.join(run, "log.txt")) as f:
        started = next(line for line in f if " started: " in line)
    with open(os.path.join(dest, "command.txt"), "w") as f:
        f.write(started)
    shutil.copyfile(os.path.join(run, "validation.csv"), os.path.join(dest, "validation.csv"))


def row(dest):
    with open(os.path.join(dest, "command.txt")) as f:
        command = f.read().split(" started: ", 1)[1].split(" (evasion")[0].strip()
    with open(os.path.join(dest, "validation.csv")) as f:
        checks = [(int(r["env_steps"]), float(r["success_rate"])) for r in csv.DictReader(f)]
    if not checks:
        sys.exit(f"screen_table: {dest}/validation.csv has no validation")
    best = max(checks, key=lambda c: c[1])  # the first of equal bests, as selection keeps it
    curve = " ".join(f"{s:.3f}" for _, s in checks)
    every = checks[0][0]
    return (f"| `{command}` | {every / 1e6:g}M | {curve} | {best[1]:.3f} ({best[0] / 1e6:g}M) "
            f"| {checks[-1][1]:.3f} ({checks[-1][0] / 1e6:g}M) |")


def main():
    if len(sys.argv) < 2:
        sys.exit("usage: screen_table.py OUT [RUN_FOLDER ...]")
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    for run in sys.argv[2:]:
        keep(out, run)
    runs = sorted(d for d in os.listdir(out) if os.path.isdir(os.path.join(out, d)))
    lines = ["| run (its seed in its command) | validated every | validation success, in order | best (env step) | last (env step) |",
             "|---|---|---|---|---|"]
    lines += [row(os.path.join(out, d)) for d in runs]
    lines += ["", "Screens of one seed a run on 1000 validation episodes of the training half per "
              "check (data/study/retune/screen_table.py)."]
    with open(os.path.join(out, "table.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
