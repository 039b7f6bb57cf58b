#!/usr/bin/env bash
# The DQN sweep behind the tuned preset (README, "The evader that wins"): each config overrides
# the paper preset; 2 seeds per cell, 200 evaluation episodes at seed base 500000 (a base of its
# own: the shipped figures use 2000000, so no setting is chosen on the episodes it is shown on).
#
#   data/study/sweep/sweep.sh            # every cell, about an hour on 2 cores
#   data/study/sweep/sweep.sh c4 c9      # only these
set -euo pipefail
cd "$(dirname "$0")/../../.."
here=data/study/sweep
out=data/runs/sweep
cargo build --release --locked
bin=target/release/evasion
# name  config  steps  scenarios...
cells=(
  "c1 c1 3000000 slow-3"
  "c2 c2 3000000 slow-3"
  "c3 c3 3000000 slow-3"
  "c4 c4 3000000 slow-3"
  "c5 c5 3000000 slow-3"
  "c6 c6 3000000 slow-3"
  "c7 c7 3000000 slow-3"
  "c8 c8 3000000 $here/slow-3-tasm.toml"
  "c9 c9 3000000 slow-3"
  "c10 c10 3000000 slow-3"
  "c11 c11 3000000 slow-3"
  "c12 c12 3000000 slow-3"
  "c13 c13 3000000 slow-3"
  "c3_10M c3 10000000 slow-3"
  "c4_10M c4 10000000 slow-3"
  "c4_10M_s4f3 c4 10000000 slow-4 fast-3"
  "c1_s4f3 c1 3000000 slow-4 fast-3"
)
for cell in "${cells[@]}"; do
  read -r name cfg steps scenarios <<<"$cell"
  if [ $# -gt 0 ] && [[ ! " $* " =~ " $name " ]]; then continue; fi
  start=$(date +%s)
  # shellcheck disable=SC2086
  "$bin" compare --scenarios $scenarios --agents dqn --seeds 2 --steps "$steps" \
    --eval-episodes 200 --seed-base 500000 --jobs 2 --preset paper --config "$here/$cfg.toml" \
    --out "$out/$name" --quiet > "$out-$name.txt"
  echo "$name: $(( $(date +%s) - start )) s"
  cat "$out-$name.txt"
done
