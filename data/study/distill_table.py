"""The distillation study's table (data/study/distill.sh): per scenario, the expert, both
students (success on held-out episodes, agreement with the expert on the training data and on
held-out states, validation success), the shipped DQN and flee.

    python3 data/study/distill_table.py RESULTS_DIR SCENARIO...
"""
import json
import sys


def rate(e):
    return "%.3f [%.3f, %.3f]" % (e["success_rate"], e["wilson_low"], e["wilson_high"])


def main():
    results, scenarios = sys.argv[1], sys.argv[2:]
    print("| scenario | planner (default) on the test episodes | expert on the test episodes | student | labelled states | agreement, training data | agreement, held-out states | validation success | held-out success | shipped DQN | flee |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for s in scenarios:
        dqn = json.load(open(f"policies/{s}-dqn.json"))["evaluation"]
        flee = json.load(open(f"{results}/{s}-flee.json"))
        planner = json.load(open(f"{results}/{s}-planner.json"))
        for width in (64, 256):
            d = json.load(open(f"{results}/{s}-{width}.json"))
            t = d["test"]
            # Results from before the teacher's values record agreement as one number.
            argmax = t["agreement"]["argmax"] if isinstance(t["agreement"], dict) else t["agreement"]
            print(
                f"| {s} | {planner['success_rate']:.2f} | {t['expert_success']:.2f} | {width}-{width} | {d['samples']:,} "
                f"| {d['train_agreement']:.3f} | {argmax:.3f} ({t['states']:,} states) "
                f"| {d['validation_success']:.3f} | {rate(d['evaluation'])} | {rate(dqn)} | {rate(flee)} |"
            )


if __name__ == "__main__":
    main()
