#!/usr/bin/env bash
# Trains the shipped Q-table policies (policies/<scenario>-qtable.bin, with a sidecar): the
# batched table, tuned preset, on the discretizer and budget chosen on training seeds
# (data/study/qtable-budget.sh, docs/study.md "Shipped Q-table policies"), seed 1 fixed in
# advance, the snapshot chosen on validation episodes of the training half; then measures them on
# the 1000 held-out episodes every shipped policy is measured on (seed base 2000000).
#
#   data/study/ship-qtable.sh        # both cores, about 15 min
#
# Run folders go to data/runs/qtable-ship/ (git-ignored); the table to
# data/study/results/qtable-ship/table.md.
set -euo pipefail
cd "$(dirname "$0")/../.."

# The grid in both regimes: at 300M env steps on training seeds 1-3 it led the k-means codebook on
# slow-3 (0.65 against 0.10 best validation) and fast-3 (0.20 against 0.14), and was still rising
# on every seed (slow-3 0.55 at 100M, 0.65 at 300M); so a billion, about 6 min of one core each.
STEPS=${STEPS:-1000000000}
SEED=${SEED:-1}
EPISODES=${EPISODES:-1000}
BASE=${BASE:-2000000}
work=data/runs/qtable-ship
out=data/study/results/qtable-ship
scenarios=(slow-3 slow-4 fast-3 fast-4)
config=data/study/qtable/grid.toml

version=$(data/study/code_version.sh)
cargo build --release --locked
bin=target/release/evasion
mkdir -p "$work" "$out"
start=$(date +%s)
for s in "${scenarios[@]}"; do echo "$s $config"; done | xargs -P 2 -L 1 sh -c '
  dir='"$work"'/$0
  # A run is reused only if it was trained with these steps and config (the file'"'"'s content).
  key="steps '"$STEPS"' $(sha256sum < "$1")"
  if [ ! -f "$dir/policy.bin" ] || [ "$(cat "$dir/ship-key" 2>/dev/null)" != "$key" ]; then
    rm -rf "$dir"
    '"$bin"' train --scenario "$0" --agent qtable --preset tuned --seed '"$SEED"' --steps '"$STEPS"' --config "$1" --out "$dir" --quiet >/dev/null
    echo "$key" > "$dir/ship-key"
  fi'
train_s=$(( $(date +%s) - start ))

rate() { python3 -c 'import json,sys; d=json.load(sys.stdin); print("%.3f [%.3f, %.3f]" % (d["success_rate"], d["wilson_low"], d["wilson_high"]))'; }
{
  echo "| scenario | discretizer | env steps | held-out success [95% Wilson] | mean survival (s) | training s |"
  echo "|---|---|---|---|---|---|"
  for s in "${scenarios[@]}"; do
    kind=$(basename "$config" .toml)
    ev=$("$bin" eval --policy "$work/$s/policy.bin" --scenario "$s" --episodes "$EPISODES" --seed-base "$BASE" --json)
    survival=$(python3 -c 'import json,sys; print("%.0f" % json.loads(sys.argv[1])["mean_survival_s"])' "$ev")
    wall=$(sed -n 's/.*finished: .* episodes, \([0-9.]*\) s of training.*/\1/p' "$work/$s/log.txt")
    echo "| $s | $kind | $STEPS | $(rate <<<"$ev") | $survival | $wall |"
    cp "$work/$s/policy.bin" "policies/$s-qtable.bin"
    cat > "policies/$s-qtable.json" <<JSON
{
  "policy": "policies/$s-qtable.bin",
  "trained_by": "evasion train --scenario $s --agent qtable --preset tuned --seed $SEED --steps $STEPS --config $config",
  "scenario_trained_on": "$s",
  "agent": "qtable-$kind",
  "preset": "tuned",
  "seed": $SEED,
  "env_steps": $STEPS,
  "code_version": "$version",
  "selected_by": "discretizer and budget chosen on training seeds 1-3 (data/study/qtable-budget.sh); seed fixed in advance; within the run, the best of the snapshots validated on validation episodes (its validation.csv)",
  "evaluation": $ev
}
JSON
  done
  echo
  echo "Success rate [95% Wilson interval] over $EPISODES held-out episodes (seed base $BASE); one"
  echo "training run per scenario (seed $SEED, $STEPS env steps, 128 games of the batched simulator)."
  echo "This invocation trained the runs missing from $work in ${train_s} s, two at a time on"
  echo "$(nproc) cores; total $(( $(date +%s) - start )) s. Code $version."
} > "$out/table.md"
cat "$out/table.md"
