#!/usr/bin/env bash
# The teacher inside learning, (b) of docs/study.md "The teacher inside learning": the DQN trained
# on reward from the distilled student's network (`evasion train --init`) against the same cell
# from nothing, on SCENARIO (slow-3), training seeds 1-3, STEPS env steps (5M), the snapshot chosen
# on 1000 validation episodes of the training half every 500k. The cell is the tuned preset with
# the student's network (plain, its width) and its decisions held 16 steps, the interval the
# student learned (data/study/retune/dqn-w<width>-k16.toml), and from the student two cells that
# keep its play at the start: exploration at its floor from the first step (-greedy-start), and
# with it a step size of 1e-4 (-greedy-start-lr-1e-4), where the width has those cells; and from
# the student held towards it by the margin loss (`evasion train --guide`, -guide-w5: weight 5
# falling to 0 over 2.5M; -guide-w5-floor1: to 1, and 1 after). The student is the shipped policies/<scenario>-distilled.bin
# (data/study/distill.sh), or STUDENT.
#
#   data/study/retune/dqn-from-distilled.sh
#
# Runs go to data/runs/retune-dqn/<scenario>-distilled/ (git-ignored); the table to
# data/study/results/retune/dqn-<scenario>-from-distilled[-w<width>]/table.md (the suffix for a
# student of another width than 256).
set -euo pipefail
cd "$(dirname "$0")/../../.."
s=${SCENARIO:-slow-3}
here=data/study/retune
export STEPS=${STEPS:-5000000} JOBS=${JOBS:-1} AGENT=dqn
student=${STUDENT:-policies/$s-distilled.bin}
cargo build --release --locked
width=$(target/release/evasion info "$student" | sed -n 's/.*hidden layers \([0-9]*\)-.*/\1/p')
cell=$here/dqn-w$width-k16.toml
[ -f "$cell" ] || { echo "dqn-from-distilled.sh: no cell for a $width-wide student ($cell)" >&2; exit 2; }
work=data/runs/retune-dqn/$s-distilled
mkdir -p "$work"
# One start for every seed: learner_cells.sh reads FROM-<seed>/policy.bin.
for seed in 1 2 3; do
  mkdir -p "$work/student-$seed"
  cp "$student" "$work/student-$seed/policy.bin"
done
out=data/study/results/retune/dqn-$s-from-distilled
[ "$width" = 256 ] || out=$out-w$width
rows=("$s|$s|from nothing|$cell" "$s|$s|from the distilled student ($student)|$cell|$work/student")
if [ -f "${cell%.toml}-greedy-start.toml" ]; then
  rows+=("$s|$s|from the student, exploration at its floor (0.02) from the start|${cell%.toml}-greedy-start.toml|$work/student"
         "$s|$s|from the student, exploration at its floor and step size 1e-4|${cell%.toml}-greedy-start-lr-1e-4.toml|$work/student")
fi
if [ -f "${cell%.toml}-guide-w5.toml" ]; then
  rows+=("$s|$s|from the student and guided by it (weight 5 falling to 0 over 2.5M)|${cell%.toml}-guide-w5.toml|$work/student|$student"
         "$s|$s|from the student and guided by it (weight 5 falling to 1 over 2.5M, 1 after)|${cell%.toml}-guide-w5-floor1.toml|$work/student|$student")
fi
data/study/learner_cells.sh "$here/dqn-tuned.toml" "$work" "$out" start \
  "The DQN from the distilled student on $s (data/study/retune/dqn-from-distilled.sh)" "${rows[@]}"
