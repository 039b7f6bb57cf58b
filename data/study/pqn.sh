#!/usr/bin/env bash
# PQN against the DQN on slow-3, slow-4, fast-3 and fast-4 (docs/study.md, "PQN"): five training
# seeds each, the tuned preset, every policy evaluated on the same held-out episodes as `compare`
# does. The DQN gets its sweep budget (3M env steps); PQN gets ten times the env steps (30M), and
# the budget that takes it the DQN's mean training wall time (measured in this invocation; the
# tuned step size has decayed to 0 at 30M, so steps past it only explore and validate).
#
#   data/study/pqn.sh              # both cores, about 40 min
#   SEEDS=2 DQN_STEPS=300000 data/study/pqn.sh   # quicker
#
# Run folders go to data/runs/pqn/ (git-ignored); results.csv, the table (table.md) and the plot
# (success.svg) to data/study/results/pqn/.
set -euo pipefail
cd "$(dirname "$0")/../.."

SEEDS=${SEEDS:-5}
DQN_STEPS=${DQN_STEPS:-3000000}
PQN_STEPS=${PQN_STEPS:-$((DQN_STEPS * 10))}
EPISODES=${EPISODES:-200}
BASE=${BASE:-2000000}  # held-out episode seeds, as the shipped policies' evaluation
JOBS=${JOBS:-2}
work=data/runs/pqn
out=data/study/results/pqn
scenarios=(slow-3 slow-4 fast-3 fast-4)

cargo build --release --locked
bin=target/release/evasion
mkdir -p "$work" "$out"
start=$(date +%s)
grid() { # agent steps folder
  "$bin" compare --scenarios "${scenarios[@]}" --agents "$1" --seeds "$SEEDS" --steps "$2" \
    --eval-episodes "$EPISODES" --seed-base "$BASE" --jobs "$JOBS" --out "$work/$3" --quiet
}
grid dqn "$DQN_STEPS" dqn
grid pqn "$PQN_STEPS" pqn-10x
# The same wall time: PQN's env steps per training second in the 10x cells times the DQN's mean
# training seconds, per regime, rounded to a whole number of 128-game rounds.
same=$(python3 data/study/pqn_table.py budget "$work/dqn/results.csv" "$work/pqn-10x/results.csv")
grid pqn "$same" pqn-same-wall
python3 data/study/pqn_table.py table "$work/dqn/results.csv" "$work/pqn-10x/results.csv" \
  "$work/pqn-same-wall/results.csv" "$out/success.svg" > "$out/table.md"
cat "$work"/{dqn,pqn-10x,pqn-same-wall}/results.csv > "$out/results.csv"
{
  echo
  echo "Held-out success (mean over $SEEDS training seeds, each on $EPISODES episodes from seed base"
  echo "$BASE) and training wall time per run; DQN $DQN_STEPS env steps, PQN $PQN_STEPS and $same."
  echo "Produced by data/study/pqn.sh in $(( $(date +%s) - start )) s, $JOBS runs at a time on $(nproc) cores, code $(git rev-parse --short HEAD)."
} >> "$out/table.md"
cat "$out/table.md"
