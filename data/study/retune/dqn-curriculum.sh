#!/usr/bin/env bash
# A curriculum from 3 to 4 pursuers for the DQN (docs/study.md, "Width and the replay ratio in the
# DQN"), as data/study/retune/curriculum.sh measures it for PQN: the tuned slow preset (256-256
# LayerNorm, an update every 32 env steps) on slow-3, training seeds 1-3, STEPS env steps (5M),
# the snapshot chosen on 1000 validation episodes of the training half every 500k; then slow-4
# for STEPS env steps from nothing, and from each seed's slow-3 policy grown to the fourth
# pursuer's entries with zero weights (`evasion train --init`, docs/learners.md).
#
#   data/study/retune/dqn-curriculum.sh      # 9 runs; the slow-3 ones are dqn-ln.sh's
#                                            # w256-ln-te32 cell (SUFFIX=-wide), reused if present
#
# Runs go to data/runs/retune-dqn/{slow-3-wide,slow-4-curriculum}/ (git-ignored); the tables to
# data/study/results/retune/dqn-curriculum{-slow-3,}/table.md.
set -euo pipefail
cd "$(dirname "$0")/../../.."
here=data/study/retune
runs=data/runs/retune-dqn
cell=$here/dqn-w256-ln-te32.toml
results=data/study/results/retune
export STEPS=${STEPS:-5000000} JOBS=${JOBS:-1} AGENT=dqn
# 1. The slow-3 runs the curriculum starts from (reused when finished).
data/study/learner_cells.sh "$here/dqn-tuned.toml" "$runs/slow-3-wide" "$results/dqn-curriculum-slow-3" \
  setting "The DQN on slow-3, the curriculum's first stage (data/study/retune/dqn-curriculum.sh)" \
  "slow-3|slow-3|tuned, the LayerNorm network at 256-256, an update every 32 env steps|$cell"
# 2. slow-4, from nothing and from the slow-3 policies.
data/study/learner_cells.sh "$here/dqn-tuned.toml" "$runs/slow-4-curriculum" \
  "$results/dqn-curriculum" start "The DQN on slow-4, 256-256 LayerNorm (data/study/retune/dqn-curriculum.sh)" \
  "slow-4|slow-4|from nothing|$cell" \
  "slow-4|slow-4|from the slow-3 run's policy ($STEPS env steps there)|$cell|$runs/slow-3-wide/slow-3--dqn-w256-ln-te32"
