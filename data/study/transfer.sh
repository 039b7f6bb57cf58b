#!/usr/bin/env bash
# The transfer study (docs/robots.md): every shipped learner's point-mass policy (DQN, PQN, Q-table), `flee` and the planner
# evaluated greedily on the same held-out episodes in its point-mass scenario and in its robot
# counterpart, with 95% Wilson intervals; plus the substep check (flee on every robot scenario at
# the default 1/50 s and at half of it). Writes data/study/transfer/table.md and results.csv.
#
#   data/study/transfer.sh                  # 200 held-out episodes per cell (seed base 3,000,000)
#   EPISODES=1000 data/study/transfer.sh    # tighter intervals, five times the time
set -euo pipefail
cd "$(dirname "$0")/../.."

EPISODES=${EPISODES:-200}
SEED_BASE=${SEED_BASE:-3000000}
out=data/study/transfer
mkdir -p "$out"
cargo build --release --locked --quiet
bin=target/release/evasion

eval_json() { # policy scenario -> one JSON line
  # --any-scenario: a point-mass policy on its robot counterpart is the point of the study.
  "$bin" eval --policy "$1" --scenario "$2" --any-scenario --episodes "$EPISODES" --seed-base "$SEED_BASE" --json
}

csv="$out/results.csv"
echo "evader,scenario,world,episodes,escaped,captured,success,wilson_low,wilson_high,mean_survival_s" > "$csv"
row() { # evader scenario world json
  python3 -c 'import json,sys; s=json.loads(sys.argv[4]); print(",".join([sys.argv[1], sys.argv[2], sys.argv[3], str(s["episodes"]), str(s["escaped"]), str(s["captured"]), "%.4f" % s["success_rate"], "%.4f" % s["wilson_low"], "%.4f" % s["wilson_high"], "%.1f" % s["mean_survival_s"]]))' "$@" >> "$csv"
}

for scenario in slow-3 slow-4 fast-3 fast-4; do
  for evader in "policies/$scenario-dqn.bin" "policies/$scenario-pqn.bin" "policies/$scenario-qtable.bin" flee planner; do
    name=$(basename "$evader" .bin)
    row "$name" "$scenario" point-mass "$(eval_json "$evader" "$scenario")"
    row "$name" "$scenario" robot "$(eval_json "$evader" "robot-$scenario")"
  done
done

# The substep check: the same robot scenarios with half the substep.
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for scenario in slow-3 slow-4 fast-3 fast-4; do
  sed -e 's/^substep = 0.02/substep = 0.01/' -e "s/^name = \"robot-$scenario\"/name = \"robot-$scenario-half-substep\"/" \
    "data/scenarios/robot-$scenario.toml" > "$tmp/robot-$scenario-half.toml"
  row flee "$scenario" robot-half-substep "$(eval_json flee "$tmp/robot-$scenario-half.toml")"
done

python3 data/study/transfer_table.py "$csv" > "$out/table.md"
cat "$out/table.md"
