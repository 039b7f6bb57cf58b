#!/usr/bin/env bash
# Trains the shipped PQN policies (policies/<scenario>-pqn.bin, with a sidecar) with the tuned
# preset and measures them on the 1000 held-out episodes the shipped DQN policies were measured
# on (seed base 2000000, which no setting was chosen on), beside the DQN's own evaluation (its
# sidecar).
#
#   data/study/ship-pqn.sh          # both cores, about 15 min
#
# Run folders go to data/runs/pqn-ship/ (git-ignored); the table to
# data/study/results/pqn-ship/table.md.
set -euo pipefail
cd "$(dirname "$0")/../.."

# The budgets fixed in advance: the slow scenarios 30M env steps (the tuned preset's step size
# decays to 0 over 30M) on the preset's 256-256 network, the snapshot chosen on 1000 validation
# episodes every 2.5M (data/study/select-1000.toml), the protocol of the retune cells that chose
# the width (docs/study.md, "The learners retuned"); the fast ones 100M with the decay stretched
# to match and the same selection (data/study/pqn-fast-100m.toml), chosen on training seeds
# (docs/study.md, "PQN").
SLOW_STEPS=${SLOW_STEPS:-30000000}
FAST_STEPS=${FAST_STEPS:-100000000}
SLOW_CONFIG=data/study/select-1000.toml
FAST_CONFIG=data/study/pqn-fast-100m.toml
SEED=${SEED:-1}        # fixed in advance: no seed is picked on held-out results
EPISODES=${EPISODES:-1000}
BASE=${BASE:-2000000}
work=data/runs/pqn-ship
out=data/study/results/pqn-ship
scenarios=(slow-3 slow-4 fast-3 fast-4)

version=$(data/study/code_version.sh)
cargo build --release --locked
bin=target/release/evasion
mkdir -p "$work" "$out"
start=$(date +%s)
# How each scenario is trained: its budget and, for the fast ones, the config stretching the decay.
steps_of() { case $1 in fast-*) echo "$FAST_STEPS" ;; *) echo "$SLOW_STEPS" ;; esac; }
config_of() { case $1 in fast-*) echo " --config $FAST_CONFIG" ;; *) echo " --config $SLOW_CONFIG" ;; esac; }
# One line per run with no trailing blank (xargs -L would join the next line to it).
for s in "${scenarios[@]}"; do echo "$s $(steps_of "$s")$(config_of "$s")"; done | xargs -P 2 -L 1 sh -c '
  scenario=$0 steps=$1; shift
  dir='"$work"'/$scenario
  # A run is reused only if it was trained with these steps and config (the file'"'"'s content).
  key="steps $steps $(cat "$2" 2>/dev/null | sha256sum)"
  if [ ! -f "$dir/policy.bin" ] || [ "$(cat "$dir/ship-key" 2>/dev/null)" != "$key" ]; then
    rm -rf "$dir"
    '"$bin"' train --scenario "$scenario" --agent pqn --preset tuned --seed '"$SEED"' --steps "$steps" "$@" --out "$dir" --quiet >/dev/null
    echo "$key" > "$dir/ship-key"
  fi'
train_s=$(( $(date +%s) - start ))

rate() { python3 -c 'import json,sys; d=json.load(sys.stdin); print("%.3f [%.3f, %.3f]" % (d["success_rate"], d["wilson_low"], d["wilson_high"]))'; }
{
  echo "| scenario | DQN, tuned preset (shipped) | PQN, tuned preset | PQN - DQN | PQN training s |"
  echo "|---|---|---|---|---|"
  for s in "${scenarios[@]}"; do
    pqn=$("$bin" eval --policy "$work/$s/policy.bin" --scenario "$s" --episodes "$EPISODES" --seed-base "$BASE" --json)
    dqn=$(python3 -c 'import json,sys; print(json.dumps(json.load(open(sys.argv[1]))["evaluation"]))' "policies/$s-dqn.json")
    diff=$(python3 -c 'import json,sys; print("%+.3f" % (json.loads(sys.argv[1])["success_rate"] - json.loads(sys.argv[2])["success_rate"]))' "$pqn" "$dqn")
    wall=$(sed -n 's/.*finished: .* episodes, \([0-9.]*\) s of training.*/\1/p' "$work/$s/log.txt")
    echo "| $s | $(rate <<<"$dqn") | $(rate <<<"$pqn") | $diff | $wall |"
    cp "$work/$s/policy.bin" "policies/$s-pqn.bin"
    cat > "policies/$s-pqn.json" <<JSON
{
  "policy": "policies/$s-pqn.bin",
  "trained_by": "evasion train --scenario $s --agent pqn --preset tuned --seed $SEED --steps $(steps_of "$s")$(config_of "$s")",
  "scenario_trained_on": "$s",
  "agent": "pqn",
  "preset": "tuned",
  "seed": $SEED,
  "env_steps": $(steps_of "$s"),
  "code_version": "$version",
  "selected_by": "seed fixed in advance; within the run, the best of the snapshots validated on validation episodes (its validation.csv)",
  "evaluation": $pqn
}
JSON
  done
  echo
  echo "Success rate [95% Wilson interval] over $EPISODES held-out episodes (seed base $BASE); one"
  echo "training run per cell (seed $SEED; $SLOW_STEPS env steps on slow with $SLOW_CONFIG, $FAST_STEPS on fast with $FAST_CONFIG). This invocation trained the runs missing from"
  echo "$work in ${train_s} s, two at a time on $(nproc) cores; total $(( $(date +%s) - start )) s. Code $version."
} > "$out/table.md"
cat "$out/table.md"
