#!/usr/bin/env bash
# The teacher inside learning by a margin loss (docs/study.md "The teacher inside learning"): the
# shipped slow DQN cell (256-256 LayerNorm, quantile targets, the step size falling over 20M env
# steps on slow-3, 40M on slow-4) held towards the distilled student's choices (`evasion train
# --guide policies/<scenario>-distilled.bin`: DQfD's margin loss on every replayed state, its
# weight 5 falling over the first half of the budget to 0, or to 1 and staying there), against the
# same cell without it; training seeds SEEDS (1-3), the snapshot chosen on 1000 validation episodes
# of the training half every 1M.
#
#   data/study/retune/dqn-guided.sh                        # slow-3, all three rows
#   SCENARIO=slow-4 SEEDS=1 data/study/retune/dqn-guided.sh  # slow-4: unguided and the floor
#
# The unguided runs are those of data/study/retune/dqn-ln.sh's quantile cells, kept in the same
# folders (data/runs/retune-dqn/<scenario>-<20m|40m>-quantile/, git-ignored) and trained if
# missing; the table goes to data/study/results/retune/dqn-<scenario>-guided[-seed<S>]/table.md
# (the suffix when SEEDS is one seed).
set -euo pipefail
cd "$(dirname "$0")/../../.."
here=data/study/retune
s=${SCENARIO:-slow-3}
case $s in
  slow-3) budget=20m half=10m ;;
  slow-4) budget=40m half=20m ;;
  *) echo "dqn-guided.sh: SCENARIO is slow-3 or slow-4, got $s" >&2; exit 2 ;;
esac
student=${STUDENT:-policies/$s-distilled.bin}
export STEPS=${budget%m}000000 JOBS=${JOBS:-2} AGENT=dqn SEEDS=${SEEDS:-"1 2 3"}
out=data/study/results/retune/dqn-$s-guided
[ "$(wc -w <<<"$SEEDS")" = 1 ] && out=$out-seed$SEEDS
cell=$here/dqn-w256-ln-te32-quantile-lr-decay-$budget
rows=("$s|$s|the shipped cell (256-256 LayerNorm, quantile targets, step size falling over ${budget^^})|$cell.toml")
# The fall to 0 was measured on slow-3 alone, where it ended below the unguided cell.
[ -f "$cell-guide-w5-$half.toml" ] && rows+=(
  "$s|$s|the same, guided by the distilled student ($student), weight 5 falling to 0 over ${half^^}|$cell-guide-w5-$half.toml|-|$student")
floor="weight 5 falling to 1 over ${half^^}, 1 after"
[ ${#rows[@]} = 2 ] && floor="the same, $floor" || floor="the same, guided by the distilled student ($student), $floor"
rows+=("$s|$s|$floor|$cell-guide-w5-$half-floor1.toml|-|$student")
data/study/learner_cells.sh "$here/dqn-tuned.toml" "data/runs/retune-dqn/$s-$budget-quantile" "$out" setting \
  "The DQN guided by the distilled student on $s (data/study/retune/dqn-guided.sh)" "${rows[@]}"
