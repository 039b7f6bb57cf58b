"""The distillation study's table (data/study/distill.sh): per scenario, the default planner and
the teacher on the same held-out test episodes, both students (success on held-out episodes,
agreement with the teacher on the training data and on held-out states, validation success),
the shipped DQN and PQN, and flee.

    python3 data/study/distill_table.py RESULTS_DIR SCENARIO...
"""
import json
import sys


def rate(e):
    return "%.3f [%.3f, %.3f]" % (e["success_rate"], e["wilson_low"], e["wilson_high"])


def shipped(scenario, learner):
    return json.load(open(f"policies/{scenario}-{learner}.json"))["evaluation"]


def expert(d):
    """The expert's words: the teacher of data/study/distill.sh, or, for a report of the protocol
    before it, the planner's stateless decision."""
    if "decision_interval" in d:
        return f"teacher, {d['teacher_budget']:,} per drive"
    return "planner, stateless, budget 2,000 (heavy 20,000)"


def main():
    results, scenarios = sys.argv[1], sys.argv[2:]
    print("| scenario | planner (default), test episodes | expert | expert, test episodes | student | decisions held (steps) "
          "| labelled states | thread-ms / label | agreement, training data | agreement, held-out states: argmax "
          "| within 0.05 (by chance) | validation success | held-out success | shipped DQN | shipped PQN | flee |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for s in scenarios:
        flee = json.load(open(f"{results}/{s}-flee.json"))
        planner = json.load(open(f"{results}/{s}-planner.json"))
        for width in (64, 256):
            d = json.load(open(f"{results}/{s}-{width}.json"))
            t, c = d["test"], d.get("labelling")
            a = t["agreement"]
            if not isinstance(a, dict):  # a report of the protocol before the teacher's values
                a = {"argmax": a}
            ms = "-" if c is None else "%.1f" % (c["seconds"] * 1e3 * c["threads"] / max(1, c["labels"]))
            within = "-" if "within_epsilon" not in a else "%.3f (%.3f)" % (a["within_epsilon"], a["chance_within_epsilon"])
            print(
                f"| {s} | {planner['success_rate']:.2f} | {expert(d)} | {t['expert_success']:.2f} | {width}-{width} "
                f"| {d.get('decision_interval', 1)} | {d['samples']:,} | {ms} | {d['train_agreement']:.3f} "
                f"| {a['argmax']:.3f} ({t['states']:,} states) | {within} "
                f"| {d['validation_success']:.3f} | {rate(d['evaluation'])} | {rate(shipped(s, 'dqn'))} "
                f"| {rate(shipped(s, 'pqn'))} | {rate(flee)} |"
            )


if __name__ == "__main__":
    main()
