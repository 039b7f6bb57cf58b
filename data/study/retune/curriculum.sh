#!/usr/bin/env bash
# A curriculum from 3 to 4 pursuers (docs/study.md, "The learners retuned"): PQN with the tuned
# preset (slow: a 256-256 network) on slow-4, training seeds 1-3, the snapshot chosen on 1000
# validation episodes of the training half every 2.5M env steps. Each seed's network starts from
# the policy of its slow-3 run of data/study/retune/pqn.sh (the same preset, 30M env steps, its
# best validated snapshot), grown to the fourth pursuer's entries with zero weights
# (`evasion train --init`, docs/learners.md), and trains 30M env steps on slow-4; beside it the
# same preset from nothing with 30M env steps (the same slow-4 budget) and 60M (the curriculum's
# total), the 60M runs with the step-size decay spread over their 60M
# (data/study/retune/pqn-wide-60m.toml), as the 30M runs spread theirs over 30M.
#
#   data/study/retune/curriculum.sh          # 9 runs of slow-3/slow-4 reused if present, 6 new
#
# Runs go to data/runs/retune-pqn/{slow-3,slow-4,slow-4-60m}/ (git-ignored; the slow-3 and
# 30M slow-4 runs are pqn.sh's `wide` cells, reused when present); the tables to
# data/study/results/retune/curriculum{,-60m}/table.md.
set -euo pipefail
cd "$(dirname "$0")/../../.."
here=data/study/retune
runs=data/runs/retune-pqn
wide=$here/pqn-wide.toml
wide60=$here/pqn-wide-60m.toml
results=data/study/results/retune
# 1. The slow-3 runs the curriculum starts from (pqn.sh's wide cell; reused when finished).
data/study/learner_cells.sh "$here/pqn-tuned.toml" "$runs/slow-3" "$results/curriculum-slow-3" \
  setting "PQN on slow-3, the curriculum's first stage (data/study/retune/curriculum.sh)" \
  "slow-3|slow-3|tuned, a 256-256 network|$wide"
# 2. slow-4 for 30M env steps, from nothing and from the slow-3 policies.
data/study/learner_cells.sh "$here/pqn-tuned.toml" "$runs/slow-4" "$results/curriculum" \
  start "PQN on slow-4, 256-256 (data/study/retune/curriculum.sh)" \
  "slow-4|slow-4|from nothing|$wide" \
  "slow-4|slow-4|from the slow-3 run's policy (30M env steps there)|$wide|$runs/slow-3/slow-3--pqn-wide"
# 3. From nothing with the curriculum's total budget, the step-size decay over that budget.
STEPS=60000000 data/study/learner_cells.sh "$here/pqn-tuned.toml" "$runs/slow-4-60m" \
  "$results/curriculum-60m" start "PQN on slow-4, 256-256 (data/study/retune/curriculum.sh)" \
  "slow-4|slow-4|from nothing, the curriculum's total env steps, the step-size decay over 60M|$wide60"
