"""Writes where the shipped learners stand against the bar, from the ship's own tables.

    python3 data/study/standing.py        # -> data/study/results/ship/standing.md

Reads the first table of data/study/results/{qtable-ship,tuned,pqn-ship}/table.md (1000 held-out
episodes each, seed base 2000000) and writes one row per scenario: the bar, each learner's
held-out success, the planner's, and which learners meet the bar. The bar is the one the study
sets for a learned evader: 0.90 on slow-3 and 0.80 on slow-4, 0.8 of the planner's success in the
fast regime; PQN must also be at least the DQN's success less 0.03. ship.sh runs this before
sync_tables.py, which puts the table in docs/study.md.
"""
import sys

RESULTS = "data/study/results"
SLOW_BAR = {"slow-3": 0.90, "slow-4": 0.80}
FAST_SHARE = 0.8
PQN_SLACK = 0.03


def rows(path):
    """The first table of `path` as dicts keyed by its header."""
    lines = []
    for line in open(path):
        if line.startswith("|"):
            lines.append([cell.strip() for cell in line.strip().strip("|").split("|")])
        elif lines:
            break
    if len(lines) < 3:
        sys.exit(f"{path}: no table")
    header, body = lines[0], lines[2:]
    return {row[0]: dict(zip(header, row)) for row in body}


def success(cell):
    """The point estimate of a `0.714 [0.685, 0.741]` cell."""
    return float(cell.split()[0])


def column(table, path, name):
    for row in table.values():
        if name not in row:
            sys.exit(f"{path}: no column '{name}'")
    return {s: success(row[name]) for s, row in table.items()}


def main():
    paths = {k: f"{RESULTS}/{k}/table.md" for k in ["qtable-ship", "tuned", "pqn-ship"]}
    tables = {k: rows(p) for k, p in paths.items()}
    qtable = column(tables["qtable-ship"], paths["qtable-ship"], "held-out success [95% Wilson]")
    dqn = column(tables["tuned"], paths["tuned"], "DQN, tuned preset")
    planner = column(tables["tuned"], paths["tuned"], "planner")
    pqn = column(tables["pqn-ship"], paths["pqn-ship"], "PQN, tuned preset")
    scenarios = list(tables["tuned"])
    for name, col in [("qtable-ship", qtable), ("pqn-ship", pqn)]:
        if set(col) != set(scenarios):
            sys.exit(f"{paths[name]}: scenarios {sorted(col)} differ from {sorted(scenarios)}")

    out = [
        "| scenario | bar | Q-table | DQN | PQN | planner | meets the bar |",
        "|---|---|---|---|---|---|---|",
    ]
    for s in scenarios:
        if s in SLOW_BAR:
            bar, bar_text = SLOW_BAR[s], f"{SLOW_BAR[s]:.2f}"
        else:
            bar = FAST_SHARE * planner[s]
            bar_text = f"{bar:.3f} ({FAST_SHARE} x {planner[s]:.3f})"
        meets = [n for n, v in [("Q-table", qtable[s]), ("DQN", dqn[s])] if v >= bar]
        if pqn[s] >= bar and pqn[s] >= dqn[s] - PQN_SLACK:
            meets.append("PQN")

        def mark(v, learner):
            return f"**{v:.3f}**" if learner in meets else f"{v:.3f}"

        out.append(
            f"| {s} | {bar_text} | {mark(qtable[s], 'Q-table')} | {mark(dqn[s], 'DQN')} "
            f"| {mark(pqn[s], 'PQN')} | {planner[s]:.3f} | {', '.join(meets) or 'none'} |"
        )
    out += [
        "",
        "Held-out success over 1000 episodes (seed base 2000000) of the shipped policies, from the",
        f"first tables of {', '.join(paths.values())}; in bold where the learner meets",
        f"the bar (PQN also within {PQN_SLACK} of the DQN).",
    ]
    with open(f"{RESULTS}/ship/standing.md", "w") as f:
        f.write("\n".join(out) + "\n")


if __name__ == "__main__":
    main()
