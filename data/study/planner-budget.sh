#!/usr/bin/env bash
# The planner's budget curves (docs/study.md, "The planner's budget curves"): each search family
# on fast-3 and fast-4 at budgets spanning 100x, on 200 training-stream episodes (run seed 99;
# never held-out ones), with the simulated steps and the wall time per decision. One process at a
# time, one thread, so the wall times are the planner's own (they still move with the machine's
# load; the simulated steps do not).
#
#   data/study/planner-budget.sh                 # 33 min on one of 2 shared cores
#   EPISODES=50 data/study/planner-budget.sh     # quicker
#
# Writes data/study/results/planner-budget/{points.jsonl,table.md,budget.svg}.
set -euo pipefail
cd "$(dirname "$0")/../.."

EPISODES=${EPISODES:-200}
SEED=${SEED:-99}
# (budget, heavy budget) pairs: the heavy budget is 10x the budget at every point.
BUDGETS=${BUDGETS:-"200 600 2000 6000 20000"}
out=data/study/results/planner-budget
mkdir -p "$out"
cargo build --release --locked
bin=target/release/evasion
start=$(date +%s)
: > "$out/points.jsonl"
for scenario in fast-3 fast-4; do
  for family in candidates shooting; do
    printf 'family = "%s"\n' "$family" > "$out/$family.toml"
    for b in $BUDGETS; do
      "$bin" planner-budget --scenario "$scenario" --config "$out/$family.toml" \
        --budget "$b" --heavy-budget $((b * 10)) --episodes "$EPISODES" --seed "$SEED" --json \
        | tee -a "$out/points.jsonl"
    done
  done
done
python3 data/study/planner_budget_table.py "$out/points.jsonl" "$out/budget.svg" > "$out/table.md"
{
  echo
  echo "Success on $EPISODES training episodes (run seed $SEED) per family, scenario and budget"
  echo "(simulated steps per search; the heavy budget applies before step 40)."
  echo "Produced by data/study/planner-budget.sh in $(( $(date +%s) - start )) s, one process on $(nproc) shared cores, code $(git rev-parse --short HEAD)."
} >> "$out/table.md"
cat "$out/table.md"
