#!/usr/bin/env bash
# The DQN with the LayerNorm network (dqn.layer_norm, docs/study.md "LayerNorm in the DQN"): the
# tuned preset, and the tuned preset with one change each (data/study/retune/dqn-*.toml), on
# SCENARIO (slow-3; a name or a scenario file), training seeds 1-3, STEPS env steps (5M), the
# snapshot chosen on 1000 validation episodes of the training half every 500k env steps; JOBS (1)
# runs at a time.
#
#   data/study/retune/dqn-ln.sh                       # 9 runs, one at a time
#   CELLS="tuned ln" STEPS=30000000 SUFFIX=-30m data/study/retune/dqn-ln.sh
#   CELLS="w256-te32 w256-ln-te32" SUFFIX=-wide data/study/retune/dqn-ln.sh   # 256-256 at an
#       update every 32 env steps, about the tuned 64-64's time per env step (dqn-speed.sh)
#   SCENARIO=data/study/retune/slow-3-time-aware.toml CELLS=w256-ln-te32 data/study/retune/dqn-ln.sh
#
# Runs go to data/runs/retune-dqn/<scenario><SUFFIX>/ (git-ignored; a file's stem names it); the
# table to data/study/results/retune/dqn-<scenario><SUFFIX>/table.md, with each cell's training seconds
# per run (the runs' log.txt) in train-seconds.md beside it.
set -euo pipefail
cd "$(dirname "$0")/../../.."
s=${SCENARIO:-slow-3}
name=$(basename "$s" .toml)
here=data/study/retune
CELLS=${CELLS:-"tuned ln ln-sync-50"}
export STEPS=${STEPS:-5000000} JOBS=${JOBS:-1} AGENT=dqn
work="data/runs/retune-dqn/$name${SUFFIX:-}"
out="data/study/results/retune/dqn-$name${SUFFIX:-}"
cells=()
for c in $CELLS; do
  case $c in
    tuned) cells+=("$s|$name|the tuned preset on 64-64, an update every 4 env steps") ;;
    *) cells+=("$s|$name|tuned, $(sed -n 's/^# DQN tuned with \(.*\)\.$/\1/p' "$here/dqn-$c.toml")|$here/dqn-$c.toml") ;;
  esac
done
mkdir -p "$out"
data/study/learner_cells.sh "$here/dqn-tuned.toml" "$work" "$out" setting \
  "The DQN on $name (data/study/retune/dqn-ln.sh)" "${cells[@]}"
{
  echo "| run folder | training seconds (log.txt) |"
  echo "|---|---|"
  for d in "$work"/*/; do
    echo "| $(basename "$d") | $(sed -n 's/.* finished: .*, \([0-9.]*\) s of training.*/\1/p' "$d/log.txt" | tail -1) |"
  done
} > "$out/train-seconds.md"
cat "$out/train-seconds.md"
