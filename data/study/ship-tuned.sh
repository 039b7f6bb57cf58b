#!/usr/bin/env bash
# Trains the shipped DQN policies with the tuned preset, and measures them against the paper
# preset (same seed, same budget), the hand-written `flee` and the `planner` ceiling on 1000
# held-out episodes that no setting was chosen on (seed base 2000000).
#
#   data/study/ship-tuned.sh                 # both cores, about 30 min
#   SLOW_STEPS=500000 FAST_STEPS=500000 PAPER_STEPS=500000 data/study/ship-tuned.sh  # quicker
#
# Run folders go to data/runs/tuned/ (git-ignored); the table goes to
# data/study/results/tuned/table.md, the policies to policies/<scenario>-dqn.bin with a sidecar.
set -euo pipefail
cd "$(dirname "$0")/../.."

# Budgets fixed in advance. The tuned slow preset kept improving to 10M steps in the sweep
# (docs/study.md, "The sweep", cell c15_10M); it gets the budget the ship's wall time affords the
# DQN's loop (56k env steps/s, docs/performance.md): 50M, about 15 min of one core, the snapshot
# chosen on 1000 validation episodes every 2.5M (data/study/select-1000.toml), so the run's
# validation.csv says whether the steps after 20M paid. The fast preset plateaus by 3M (the
# retune's fast cells); the paper preset keeps 3M.
SLOW_STEPS=${SLOW_STEPS:-50000000}
SLOW_CONFIG=data/study/select-1000.toml
FAST_STEPS=${FAST_STEPS:-3000000}
PAPER_STEPS=${PAPER_STEPS:-3000000}
SEED=${SEED:-1}        # fixed in advance: no seed is picked on held-out results
EPISODES=${EPISODES:-1000}
BASE=${BASE:-2000000}
work=data/runs/tuned
out=data/study/results/tuned
scenarios=(slow-3 slow-4 fast-3 fast-4)

version=$(data/study/code_version.sh)
cargo build --release --locked
bin=target/release/evasion
mkdir -p "$work" "$out"
start=$(date +%s)

# 1. Train: the tuned and the paper preset on every scenario, two runs at a time.
for s in "${scenarios[@]}"; do
  for preset in tuned paper; do
    echo "$s $preset"
  done
done | xargs -P 2 -n 2 sh -c '
  dir='"$work"'/$0-$1
  case "$1-$0" in
    paper-*) steps='"$PAPER_STEPS"' ;;
    tuned-slow-*) steps='"$SLOW_STEPS"' config="--config '"$SLOW_CONFIG"'" ;;
    *) steps='"$FAST_STEPS"' config= ;;
  esac
  # A run is reused only if it was trained with these steps and this selection.
  if [ ! -f "$dir/policy.bin" ] || [ "$(cat "$dir/ship-key" 2>/dev/null)" != "steps $steps $config" ]; then
    rm -rf "$dir"
    '"$bin"' train --scenario "$0" --agent dqn --preset "$1" --seed '"$SEED"' --steps "$steps" $config --out "$dir" --quiet >/dev/null
    echo "steps $steps $config" > "$dir/ship-key"
  fi'
train_s=$(( $(date +%s) - start ))

# 2. Evaluate every evader on the same held-out episodes.
ev() { "$bin" eval --policy "$1" --scenario "$2" --episodes "$EPISODES" --seed-base "$BASE" --json; }
rate() { python3 -c 'import json,sys; d=json.load(sys.stdin); print("%.3f [%.3f, %.3f]" % (d["success_rate"], d["wilson_low"], d["wilson_high"]))'; }
{
  echo "| scenario | flee | DQN, paper preset | DQN, tuned preset | planner | tuned / planner |"
  echo "|---|---|---|---|---|---|"
  for s in "${scenarios[@]}"; do
    flee=$(ev flee "$s")
    planner=$(ev planner "$s")
    paper=$(ev "$work/$s-paper/policy.bin" "$s")
    tuned=$(ev "$work/$s-tuned/policy.bin" "$s")
    ratio=$(python3 -c 'import json,sys; t=json.loads(sys.argv[1]); p=json.loads(sys.argv[2]); print("%.2f" % (t["success_rate"]/p["success_rate"]) if p["success_rate"] else "-")' "$tuned" "$planner")
    echo "| $s | $(rate <<<"$flee") | $(rate <<<"$paper") | $(rate <<<"$tuned") | $(rate <<<"$planner") | $ratio |"
    cp "$work/$s-tuned/policy.bin" "policies/$s-dqn.bin"
    case "$s" in slow-*) steps=$SLOW_STEPS config=" --config $SLOW_CONFIG" ;; *) steps=$FAST_STEPS config= ;; esac
    cat > "policies/$s-dqn.json" <<JSON
{
  "policy": "policies/$s-dqn.bin",
  "trained_by": "evasion train --scenario $s --agent dqn --preset tuned --seed $SEED --steps $steps$config",
  "scenario_trained_on": "$s",
  "agent": "dqn",
  "preset": "tuned",
  "seed": $SEED,
  "env_steps": $steps,
  "code_version": "$version",
  "selected_by": "seed fixed in advance; within the run, the best of the snapshots validated on validation episodes (its validation.csv)",
  "evaluation": $tuned
}
JSON
  done
  echo
  echo "Success rate [95% Wilson interval] over $EPISODES held-out episodes (seed base $BASE); one"
  echo "training run per cell (seed $SEED; tuned preset $SLOW_STEPS env steps in the slow regime with $SLOW_CONFIG and"
  echo "$FAST_STEPS in the fast one, paper preset $PAPER_STEPS). This invocation trained the runs missing"
  echo "from $work in ${train_s} s, two at a time on $(nproc) cores; total $(( $(date +%s) - start )) s. Code $version."
} > "$out/table.md"
cat "$out/table.md"
