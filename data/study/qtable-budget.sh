#!/usr/bin/env bash
# The shipped Q-table's discretizer and budget, chosen on training seeds (docs/study.md,
# "Shipped Q-table policies"): the batched table (128 games, tuned preset) with the feature grid
# and with the k-means codebook, STEPS env steps (300M) on slow-3 and fast-3 (each regime's
# choice is shipped on its 4-pursuer scenario too), training seeds 1-3,
# validated on 1000 episodes of the training half every 10M env steps, so one run's validation
# curve also says where more budget stops paying.
#
#   data/study/qtable-budget.sh      # 12 runs, two at a time (data/study/learner_cells.sh)
#
# Runs go to data/runs/qtable-budget/<discretizer>/ (git-ignored); each discretizer's table to
# data/study/results/qtable-budget/<discretizer>/table.md, the budget table of both to
# data/study/results/qtable-budget/table.md.
set -euo pipefail
cd "$(dirname "$0")/../.."
export STEPS=${STEPS:-300000000} AGENT=qtable
for d in grid kmeans; do
  data/study/learner_cells.sh "data/study/qtable/$d.toml" "data/runs/qtable-budget/$d" \
    "data/study/results/qtable-budget/$d" discretizer \
    "The batched Q-table (data/study/qtable-budget.sh), tuned preset, data/study/qtable/$d.toml" \
    "slow-3|slow-3|$d" "fast-3|fast-3|$d"
done
# Where more budget stops paying: the mean over seeds of the best validation up to each budget.
python3 - "$STEPS" > data/study/results/qtable-budget/table.md <<'PY'
import csv, statistics, sys
steps = int(sys.argv[1])
budgets = [b for b in (10_000_000, 30_000_000, 100_000_000, 300_000_000, 1_000_000_000) if b <= steps]
print("| scenario | discretizer | " + " | ".join(f"best validation to {b // 1_000_000}M" for b in budgets) + " |")
print("|---|---|" + "---|" * len(budgets))
for s in ("slow-3", "fast-3"):
    for d in ("grid", "kmeans"):
        runs = [list(csv.DictReader(open(f"data/runs/qtable-budget/{d}/{s}-{seed}/validation.csv"))) for seed in (1, 2, 3)]
        cells = []
        for b in budgets:
            cells.append(statistics.mean(max(float(r["success_rate"]) for r in run if int(r["env_steps"]) <= b) for run in runs))
        print(f"| {s} | {d} | " + " | ".join("%.3f" % c for c in cells) + " |")
PY
{
  echo
  echo "Mean over training seeds 1-3 of the best of the validations (1000 episodes of the training half,"
  echo "every 10M env steps) up to each budget; data/study/qtable-budget.sh, code $(git rev-parse --short HEAD)."
} >> data/study/results/qtable-budget/table.md
cat data/study/results/qtable-budget/table.md
