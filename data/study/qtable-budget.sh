#!/usr/bin/env bash
# The shipped Q-table's discretizer and budget, chosen on training seeds (docs/study.md,
# "Shipped Q-table policies"): the batched table (128 games, tuned preset) with the feature grid
# and with the k-means codebook, STEPS env steps (300M) on each scenario, training seeds 1-3,
# validated on 1000 episodes of the training half every 10M env steps, so one run's validation
# curve also says where more budget stops paying.
#
#   data/study/qtable-budget.sh      # 24 runs, two at a time (data/study/learner_cells.sh)
#
# Runs go to data/runs/qtable-budget/<discretizer>/ (git-ignored); the tables to
# data/study/results/qtable-budget/<discretizer>/table.md.
set -euo pipefail
cd "$(dirname "$0")/../.."
export STEPS=${STEPS:-300000000} AGENT=qtable
for d in grid kmeans; do
  data/study/learner_cells.sh "data/study/qtable/$d.toml" "data/runs/qtable-budget/$d" \
    "data/study/results/qtable-budget/$d" discretizer \
    "The batched Q-table (data/study/qtable-budget.sh), tuned preset, data/study/qtable/$d.toml" \
    "slow-3|slow-3|$d" "slow-4|slow-4|$d" "fast-3|fast-3|$d" "fast-4|fast-4|$d"
done
