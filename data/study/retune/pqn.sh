#!/usr/bin/env bash
# PQN retuned on the corrected objective, slow regime (docs/study.md, "The learners retuned"):
# the tuned preset and one change each (data/study/retune/pqn-*.toml, or the time observed:
# data/study/retune/<scenario>-time-aware.toml) on SCENARIO (slow-3),
# training seeds 1-3, STEPS env steps (30M), the snapshot chosen on 1000 validation episodes of
# the training half every 2.5M env steps.
#
#   data/study/retune/pqn.sh                          # 18 runs, two at a time
#   STEPS=100000000 SUFFIX=-100m data/study/retune/pqn.sh
#
# Runs go to data/runs/retune-pqn/<scenario><SUFFIX>/ (git-ignored); the table to
# data/study/results/retune/pqn-<scenario><SUFFIX>/table.md.
set -euo pipefail
cd "$(dirname "$0")/../../.."
s=${SCENARIO:-slow-3}
here=data/study/retune
CELLS=${CELLS:-"tuned omega-0.995 omega-0.9975 lambda-0.9 hold-8 wide time-aware"}
cells=()
for c in $CELLS; do
  case $c in
    tuned) cells+=("$s|$s|the tuned preset") ;;
    # The scenario with the remaining fraction of T observed, the tuned preset.
    time-aware) cells+=("$here/$s-time-aware.toml|$s|the tuned preset, the remaining fraction of T observed") ;;
    *) cells+=("$s|$s|tuned, $(sed -n 's/^# PQN tuned with \(.*\)\.$/\1/p' "$here/pqn-$c.toml")|$here/pqn-$c.toml") ;;
  esac
done
mkdir -p data/study/results/retune
data/study/learner_cells.sh "$here/pqn-tuned.toml" "data/runs/retune-pqn/$s${SUFFIX:-}" \
  "data/study/results/retune/pqn-$s${SUFFIX:-}" setting "PQN on $s (data/study/retune/pqn.sh)" "${cells[@]}"
