"""The students-shown-the-teacher table (docs/study.md, "The planner as a teacher") from the
results data/study/teacher.sh writes: one row per results file, in a fixed order.

    python3 data/study/teacher_table.py data/study/results/teacher-study
"""
import json
import pathlib
import sys

LOSS = {"values": "value regression", "soft": "soft cross-entropy, T 0.05"}


def choices(headings):
    return "5 drives" if headings == 0 else f"flee + {headings} headings"


def observation(d):
    return "scenario's own" if d.get("untimed") else "+ time, start margins"


def row(d):
    t, c = d["test"], d["labelling"]
    a = t["agreement"]
    ms = c["seconds"] * 1e3 * c["threads"] / max(1, c["labels"])
    chance = a.get("chance_within_epsilon")
    return (
        f'| {d["scenario"]} | {observation(d)} | {d["width"]}-{d["width"]} | {choices(d.get("headings", 0))} '
        f'| {d.get("decision_interval", 1)} | {LOSS[d.get("loss", "values")]} '
        f'| {d.get("iteration_count", 5)} x {d.get("episodes", 25)} x {d.get("epochs", 8)} | {d["samples"]:,} '
        f'| {d["validation_success"]:.3f} | {t["expert_success"]:.3f} ({t["episodes"]}) '
        f'| {a["argmax"]:.3f} | {a["within_epsilon"]:.3f} | {"-" if chance is None else f"{chance:.3f}"} '
        f'| {c["labels"]:,} | {ms:.1f} | {d["wall_s"]} |'
    )


def main():
    results = pathlib.Path(sys.argv[1])
    runs = [json.load(open(p)) for p in sorted(results.glob("*.json"))]
    runs.sort(key=lambda d: (d["scenario"], d.get("untimed", False), d.get("decision_interval", 1),
                             d.get("headings", 0), d.get("loss", "values"), d.get("episodes", 25),
                             d.get("epochs", 8), d.get("iteration_count", 5), d["width"]))
    print("| scenario | observation | student | choices | decisions held (steps) | loss "
          "| iterations x episodes x epochs | labelled states | success, 200 validation episodes "
          "| teacher's success (test episodes) | agreement, argmax | within 0.05 | within 0.05 by chance "
          "| labels made | thread-ms / label | wall s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for d in runs:
        print(row(d))


main()
