"""Writes where the shipped learners stand against the bar, from the ship's records.

    python3 data/study/standing.py        # -> data/study/results/ship/standing.md

Reads data/study/results/{qtable,dqn,pqn}-ship/runs.json (written by data/study/ship.py: 1000
held-out episodes each, seed base 2000000) and writes one row per scenario: the bar, each
learner's held-out success, the planner's (a baseline of the DQN's record), and which learners
meet the bar. The bar is the one the study sets for a learned evader: 0.90 on slow-3 and 0.80 on
slow-4, 0.8 of the planner's success in the fast regime; PQN must also be at least the DQN's
success less 0.03. ship.py writes this before sync_tables.py, which puts the table in docs/study.md.
"""
import json
import sys

RESULTS = "data/study/results"
LEARNERS = [("qtable", "Q-table"), ("dqn", "DQN"), ("pqn", "PQN")]
SLOW_BAR = {"slow-3": 0.90, "slow-4": 0.80}
FAST_SHARE = 0.8
PQN_SLACK = 0.03


def record_path(learner):
    return f"{RESULTS}/{learner}-ship/runs.json"


def shipped(record):
    """Held-out success of each scenario's shipped policy in a learner's record."""
    return {r["scenario"]: r["evaluation"]["success_rate"] for r in record["runs"] if r["shipped"]}


def table(records):
    """The standing table's lines from the records of data/study/ship.py, keyed by learner."""
    success = {name: shipped(records[name]) for name, _ in LEARNERS}
    # Rounded as the learners' own tables show them, and compared as shown.
    planner = {b["scenario"]: round(b["evaluation"]["success_rate"], 3)
               for b in records["dqn"]["baselines"] if b["evader"] == "planner"}
    scenarios = list(success["dqn"])
    for name, _ in LEARNERS:
        if set(success[name]) != set(scenarios):
            sys.exit(f"{record_path(name)}: scenarios {sorted(success[name])} differ from {sorted(scenarios)}")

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
        shown = {label: round(success[name][s], 3) for name, label in LEARNERS}
        meets = [n for n in ["Q-table", "DQN"] if shown[n] >= bar]
        if shown["PQN"] >= bar and shown["PQN"] >= shown["DQN"] - PQN_SLACK:
            meets.append("PQN")

        def mark(learner):
            v = f"{shown[learner]:.3f}"
            return f"**{v}**" if learner in meets else v

        out.append(
            f"| {s} | {bar_text} | {mark('Q-table')} | {mark('DQN')} "
            f"| {mark('PQN')} | {planner[s]:.3f} | {', '.join(meets) or 'none'} |"
        )
    return out + [
        "",
        "Held-out success over 1000 episodes (seed base 2000000) of the shipped policies, from the",
        f"records {', '.join(record_path(n) for n, _ in LEARNERS)} (the planner's",
        f"in the DQN's); in bold where the learner meets the bar (PQN also within {PQN_SLACK} of the DQN).",
    ]


def write(records, path=f"{RESULTS}/ship/standing.md"):
    with open(path, "w") as f:
        f.write("\n".join(table(records)) + "\n")


def main():
    write({name: json.load(open(record_path(name))) for name, _ in LEARNERS})


if __name__ == "__main__":
    main()
