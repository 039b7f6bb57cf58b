#!/usr/bin/env bash
# The teacher inside learning by a margin loss (docs/study.md "The teacher inside learning"): the
# shipped slow-3 DQN cell (256-256 LayerNorm, quantile targets, the step size falling over 20M env
# steps) held towards the distilled student's choices (`evasion train --guide
# policies/slow-3-distilled.bin`, the margin loss of DQfD on every replayed state, its weight 5
# falling over the first 10M env steps to 0, or to 1 and staying there), against the same cell
# without it; training seeds 1-3, the snapshot chosen on 1000 validation episodes of the training
# half every 1M.
#
#   data/study/retune/dqn-guided.sh
#
# The unguided runs are those of data/study/retune/dqn-ln.sh's 20M quantile cell, kept in the same
# folder (data/runs/retune-dqn/slow-3-20m-quantile/, git-ignored) and trained if missing; the
# table goes to data/study/results/retune/dqn-slow-3-guided/table.md.
set -euo pipefail
cd "$(dirname "$0")/../../.."
here=data/study/retune
student=${STUDENT:-policies/slow-3-distilled.bin}
export STEPS=20000000 JOBS=${JOBS:-2} AGENT=dqn
data/study/learner_cells.sh "$here/dqn-tuned.toml" data/runs/retune-dqn/slow-3-20m-quantile \
  data/study/results/retune/dqn-slow-3-guided setting \
  "The DQN guided by the distilled student on slow-3 (data/study/retune/dqn-guided.sh)" \
  "slow-3|slow-3|the shipped cell (256-256 LayerNorm, quantile targets, step size falling over 20M)|$here/dqn-w256-ln-te32-quantile-lr-decay-20m.toml" \
  "slow-3|slow-3|the same, guided by the distilled student ($student), weight 5 falling to 0 over 10M|$here/dqn-w256-ln-te32-quantile-lr-decay-20m-guide-w5-10m.toml|-|$student" \
  "slow-3|slow-3|the same, weight 5 falling to 1 over 10M, 1 after|$here/dqn-w256-ln-te32-quantile-lr-decay-20m-guide-w5-10m-floor1.toml|-|$student"
