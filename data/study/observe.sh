#!/usr/bin/env bash
# What decides the fast task, observed (docs/study.md, "The fast bias"): PQN (tuned preset, omega
# 0.9, snapshot on 1000 validation episodes every 2.5M env steps) on SCENARIO with d = 0, without
# and with `observation.time_aware` + `observation.start_margin`, on training seeds 1-3; the cells
# without are data/study/bias.sh's (OMEGA=0.9), rerun here only if missing.
#
#   data/study/observe.sh                     # fast-3, 6 runs of 30M env steps, 2 at a time
#   SCENARIO=fast-4 data/study/observe.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
SCENARIO=${SCENARIO:-fast-3}
CONFIG=data/study/bias/omega-0.9.toml
sub=omega-0.9
[ "$SCENARIO" = fast-3 ] || sub=$SCENARIO/omega-0.9
work=data/runs/bias/$sub
out=data/study/results/observe/$SCENARIO
s=$SCENARIO
exec data/study/learner_cells.sh "$CONFIG" "$work" "$out" observation \
  "PQN on $s with d = 0 (data/study/observe.sh), tuned preset with omega 0.9 ($CONFIG)" \
  "data/study/bias/$s-no-bias.toml|$s, d = 0|relative (no time, no start distances)" \
  "data/study/bias/$s-no-bias-observed.toml|$s, d = 0|relative + remaining fraction of T + margin to each start distance"
