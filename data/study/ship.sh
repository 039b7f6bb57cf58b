#!/usr/bin/env bash
# Ships every policy once: retrains each shipped learner from nothing on this code, writes the
# policies and their sidecars, and puts every results table the README and docs/ quote in place.
#
#   data/study/ship.sh            # from nothing: about 4 h on 2 cores, most of it the planner's labels
#   FRESH=learners data/study/ship.sh   # the learners from nothing (about 2 h), the distilled
#                                       # students and their reports kept from an earlier run
#   FRESH=0 data/study/ship.sh    # reuse the run folders and labels already in data/runs/
#
# In order, each script's header says what it trains and how its budget was chosen (on training
# seeds only; every shipped figure is on 1000 held-out episodes, seed base 2000000):
#   data/study/ship-qtable.sh     the batched Q-table        policies/<scenario>-qtable.bin
#   data/study/ship-tuned.sh      the DQN, tuned and paper   policies/<scenario>-dqn.bin
#   data/study/ship-pqn.sh        PQN                        policies/<scenario>-pqn.bin
#   data/study/distill.sh         the planner distilled      policies/<scenario>-distilled.bin
#   data/study/transfer.sh        the learners' policies on robots (docs/robots.md)
# then data/study/standing.py (the learners against the bar) and data/study/sync_tables.py. Each
# learner is deterministic given its seed, so a rerun on the same code writes the same policy bytes.
# The wall time of each step is appended to data/study/results/ship/wall.md.
set -euo pipefail
cd "$(dirname "$0")/../.."
FRESH=${FRESH:-1}
out=data/study/results/ship
mkdir -p "$out"
case "$FRESH" in
  1 | learners)
    # From nothing: no run folder of an earlier code is reused.
    rm -rf data/runs/qtable-ship data/runs/tuned data/runs/pqn-ship
    if [ "$FRESH" = 1 ]; then
      # The distillation too: its labels and students depend on the planner, the simulator and
      # the supervised fit alone, none of which a learner's preset touches.
      rm -rf data/runs/distill-study
      rm -f data/study/results/distill-study/*.json
    fi
    ;;
  0) ;;
  *) echo "ship.sh: FRESH must be 1, learners or 0, got '$FRESH'" >&2; exit 2 ;;
esac
cargo build --release --locked
version=$(data/study/code_version.sh)
start=$(date +%s)
{
  echo "| step | wall s |"
  echo "|---|---|"
} > "$out/wall.md"
for step in ship-qtable.sh ship-tuned.sh ship-pqn.sh distill.sh transfer.sh; do
  t0=$(date +%s)
  "data/study/$step"
  echo "| data/study/$step | $(( $(date +%s) - t0 )) |" >> "$out/wall.md"
done
python3 data/study/standing.py
python3 data/study/sync_tables.py
{
  echo "| all | $(( $(date +%s) - start )) |"
  echo
  echo "data/study/ship.sh (FRESH=$FRESH) on $(nproc) cores, code $version."
} >> "$out/wall.md"
cat "$out/wall.md"
