#!/usr/bin/env bash
# The fast bias (docs/study.md, "The fast bias"): PQN (tuned preset, omega OMEGA, the snapshot
# chosen on 1000 validation episodes every 2.5M env steps) on SCENARIO (fast-3) with the paper's bias, with
# `reward.escape_keeps_bias`, and with no bias, on training seeds 1-3; measured on validation
# episodes of the training half only.
#
#   data/study/bias.sh               # omega 0.99: 9 runs of 30M env steps, JOBS at a time (default 2;
#                                    # data/study/learner_cells.sh trains and tabulates)
#   OMEGA=0.9 data/study/bias.sh     # the tuned fast preset's horizon
#   SCENARIO=fast-4 OMEGA=0.9 data/study/bias.sh
#
# Runs go to data/runs/bias/omega-OMEGA/ (git-ignored); the table to
# data/study/results/bias/omega-OMEGA/table.md (fast-3) or .../SCENARIO/omega-OMEGA/table.md.
set -euo pipefail
cd "$(dirname "$0")/../.."
OMEGA=${OMEGA:-0.99}
SCENARIO=${SCENARIO:-fast-3}
CONFIG=data/study/bias/omega-$OMEGA.toml
sub=omega-$OMEGA
[ "$SCENARIO" = fast-3 ] || sub=$SCENARIO/omega-$OMEGA
work=data/runs/bias/$sub
out=data/study/results/bias/$sub
s=$SCENARIO
exec data/study/learner_cells.sh "$CONFIG" "$work" "$out" reward \
  "PQN on $s (data/study/bias.sh), tuned preset with omega $OMEGA ($CONFIG)" \
  "$s|$s|paper: d = 1.5/n every step" \
  "data/study/bias/$s-keeps-bias.toml|$s-keeps-bias|an escape keeps the bias of the steps it leaves" \
  "data/study/bias/$s-no-bias.toml|$s-no-bias|d = 0"
