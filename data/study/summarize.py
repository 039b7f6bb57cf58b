"""Condenses the study's compare reports into the tables docs/study.md shows.

Reads data/study/results/{main,paper,ablations,tuned-ablations/*}/report.md (written by
`evasion compare`) and prints markdown: success (IQM across seeds, stratified-bootstrap 95% CI) and mean survival per evader for
slow and fast regimes and n = 3..8, and each ablation next to its base scenario. Each table is
also written alone to data/study/results/summary/{success,survival,claims,choices}.md, the files
docs/study.md quotes (data/study/sync_tables.py).
"""
import glob
import os
import re
import sys

root = sys.argv[1] if len(sys.argv) > 1 else "data/study/results"
tables = {}


def table(name, title, header, lines):
    """Prints a titled table and keeps it for data/study/results/summary/<name>.md."""
    text = "\n".join([header, "|---|" + "---|" * (header.count("|") - 2)] + lines) + "\n"
    print(f"**{title}**\n")
    print(text)
    tables[name] = text


def short_ci(text):
    """`[0.180, 0.283] †` -> `[0.18, 0.28]†` (the dagger marks a baseline's Wilson interval)."""
    lo, hi = (float(x) for x in re.findall(r"[0-9.]+", text)[:2])
    return f"[{lo:.2f}, {hi:.2f}]" + ("†" if "†" in text else "")


def rows(path):
    out = []
    for line in open(path):
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 7 and re.fullmatch(r"\d+", cells[1] or "x"):
            out.append({"scenario": cells[0], "n": int(cells[1]), "agent": cells[2], "runs": cells[3],
                        "iqm": float(cells[4]), "ci": short_ci(cells[5]),
                        "survival": float(cells[6])})
    return out


main = rows(f"{root}/main/report.md")
agents = ["random", "straight", "flee", "planner", "qtable-grid", "qtable-kmeans", "dqn"]
# The paper preset's learners (data/study/results/paper), as extra rows.
try:
    for r in rows(f"{root}/paper/report.md"):
        main.append(dict(r, agent=r["agent"] + " (paper preset)"))
    agents += ["qtable-grid (paper preset)", "dqn (paper preset)"]
except FileNotFoundError:
    pass
ns = sorted({r["n"] for r in main})
for file, title, fmt in (("success", "Held-out success rate: IQM across 5 seeds [95% CI]", "{iqm:.2f} {ci}"),
                         ("survival", "Mean survival time (s) over the same held-out episodes", "{survival:.0f}")):
    lines = []
    for a in agents:
        cells = []
        for regime in ("slow-3", "fast-3"):
            for n in ns:
                name = regime if n == 3 else f"{regime}@n{n}"
                r = next((r for r in main if r["scenario"] == name and r["agent"] == a), None)
                cells.append(fmt.format(**r) if r else "-")
        lines.append(f"| {a} | " + " | ".join(cells) + " |")
    table(file, title, "| evader | " + " | ".join(f"slow n={n}" for n in ns) + " | "
          + " | ".join(f"fast n={n}" for n in ns) + " |", lines)

try:
    abl = rows(f"{root}/ablations/report.md")
except FileNotFoundError:
    abl = []
labels = {"": "as shipped (adaptive schedule, difference shaping, world-frame actions, relative layout)",
          "-body": "(i) body-frame manoeuvres instead of world-frame",
          "-nopot": "(ii) potential terms off (theta_1 = theta_2 = 0)",
          "-dense": "(iii) dense weights only",
          "-sparse": "(iii) sparse weights only",
          "-pbrs": "potential-based shaping of r_g, r_v",
          "-paperobs": "eq. 19's observation instead of the relative one"}
lines = []
for suffix, label in labels.items():
    cells = []
    for base in ("slow-3", "fast-3"):
        r = next((r for r in abl if r["scenario"] == base + suffix), None)
        cells.append(f"{r['iqm']:.2f} {r['ci']}; {r['survival']:.0f} s" if r else "-")
    lines.append(f"| {label} | " + " | ".join(cells) + " |")
table("claims", "DQN, one setting changed at a time (IQM held-out success across 5 seeds [95% CI]; mean survival s)",
      "| variant | slow-3 | fast-3 |", lines)

# The tuned preset's choices one at a time (data/study/results/tuned-ablations/<variant>/).
choices = [("as tuned (slow: discount 0.999, 3-step returns, decisions held 4 steps; both: moving-average "
            "policy, snapshot selection)", None, None),
           ("without the moving-average policy", "slow-3-no-average", "fast-3-no-average"),
           ("held decisions switched (slow: off; fast: on, 4 steps)", "slow-3-no-hold", "fast-3-hold-4"),
           ("horizon switched (slow: discount 0.9, 1-step; fast: 0.999, 3-step)", "slow-3-short-horizon",
            "fast-3-long-horizon"),
           ("without snapshot selection (the last snapshot)", "slow-3-no-selection", "fast-3-no-selection"),
           ("+ dueling head", "slow-3-dueling", "fast-3-dueling"),
           ("+ prioritized replay", "slow-3-prioritized", "fast-3-prioritized"),
           ("+ hidden layers 128-128", "slow-3-wide", "fast-3-wide"),
           ("+ time and start-margin observations", "slow-3-time-margin", "fast-3-time-margin")]
if glob.glob(f"{root}/tuned-ablations/*/report.md"):
    lines = []
    for label, slow, fast in choices:
        cells = []
        for base, variant in (("slow-3", slow), ("fast-3", fast)):
            try:
                found = main if variant is None else rows(f"{root}/tuned-ablations/{variant}/report.md")
            except FileNotFoundError:
                found = []
            r = next((r for r in found if r["scenario"].startswith(base) and r["n"] == 3 and r["agent"] == "dqn"),
                     None)
            cells.append(f"{r['iqm']:.2f} {r['ci']}; {r['survival']:.0f} s" if r else "-")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    table("choices", "The tuned preset's choices one at a time (DQN, IQM held-out success across 5 seeds [95% CI]; "
          "mean survival s)", "| variant | slow-3 | fast-3 |", lines)

os.makedirs(f"{root}/summary", exist_ok=True)
for name, text in tables.items():
    with open(f"{root}/summary/{name}.md", "w") as f:
        f.write(text)
