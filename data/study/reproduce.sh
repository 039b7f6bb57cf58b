#!/usr/bin/env bash
# Regenerates the study: the learner comparison (slow and fast regimes, n = 3..8 with the tuned
# preset and the planner's ceiling, n = 3..6 with the paper preset), and the ablations of the
# paper's claims and of the tuned preset's choices. (The shipped policies come from
# data/study/ship.sh, which chooses on training seeds; the distilled planner is measured by
# data/study/distill.sh on 1000 held-out episodes.) A rerun skips the compare runs already
# finished.
#
#   data/study/reproduce.sh            # full study (5 seeds, 1M env steps per learner run)
#   STEPS=200000 SEEDS=3 data/study/reproduce.sh   # a quicker, smaller version
#
# Run folders go to data/runs/study/ (git-ignored, large: DQN checkpoints hold the replay buffer);
# the reports, tables and plots are copied to data/study/results/.
set -euo pipefail
cd "$(dirname "$0")/../.."

STEPS=${STEPS:-1000000}
SEEDS=${SEEDS:-5}
JOBS=${JOBS:-2}
EVAL=${EVAL:-200}
work=data/runs/study
out=data/study/results

cargo build --release --locked
bin=target/release/evasion
common=(--seeds "$SEEDS" --steps "$STEPS" --jobs "$JOBS" --eval-episodes "$EVAL" --threshold 0.2 --quiet)
start=$(date +%s)

# 1. Every evader on slow and fast scenarios with 3..8 pursuers, the same budget per learner, the
#    learners with the tuned preset, and the planner's ceiling beside them.
"$bin" compare --scenarios slow-3 fast-3 --pursuers 3 4 5 6 7 8 --preset tuned \
  --agents random straight flee planner qtable-grid qtable-kmeans dqn "${common[@]}" --out "$work/main"

# 1b. The paper's learner settings, one flag away, where the comparison's bar is set (n = 3..6).
"$bin" compare --scenarios slow-3 fast-3 --pursuers 3 4 5 6 --preset paper \
  --agents qtable-grid dqn "${common[@]}" --out "$work/paper"

# 2. The paper's claims, one setting changed at a time, DQN on slow-3 and fast-3.
"$bin" compare --scenarios slow-3 data/study/slow-3-*.toml fast-3 data/study/fast-3-*.toml \
  --agents dqn "${common[@]}" --out "$work/ablations"

# 2b. The tuned preset's choices one at a time (DQN, slow-3 and fast-3): each undone, or an option
#     it leaves off added. Configs over the tuned preset (or, to drop the moving average, which a
#     config cannot unset, over the paper preset with the regime's other tuned choices) are in
#     data/study/tuned-ablations/.
ta=data/study/tuned-ablations
while read -r name scenario preset config; do
  args=()
  [ "$config" != - ] && args=(--config "$ta/$config.toml")
  "$bin" compare --scenarios "$scenario" --agents dqn --preset "$preset" "${args[@]}" "${common[@]}" \
    --out "$work/tuned-ablations/$name"
done <<'VARIANTS'
slow-3-no-average slow-3 paper slow-no-average
slow-3-no-hold slow-3 tuned no-hold
slow-3-short-horizon slow-3 tuned short-horizon
slow-3-no-selection slow-3 tuned no-selection
slow-3-dueling slow-3 tuned dueling
slow-3-prioritized slow-3 tuned prioritized
slow-3-wide slow-3 tuned wide
slow-3-time-margin data/study/sweep/slow-3-tasm.toml tuned -
fast-3-no-average fast-3 paper fast-no-average
fast-3-hold-4 fast-3 tuned hold-4
fast-3-long-horizon fast-3 tuned long-horizon
fast-3-no-selection fast-3 tuned no-selection
fast-3-dueling fast-3 tuned dueling
fast-3-prioritized fast-3 tuned prioritized
fast-3-wide fast-3 tuned wide
fast-3-time-margin data/study/sweep/fast-3-tasm.toml tuned -
VARIANTS

for part in main paper ablations; do
  mkdir -p "$out/$part"
  cp "$work/$part/report.md" "$work/$part/results.csv" "$out/$part/"
  rm -rf "$out/$part/plots" && cp -r "$work/$part/plots" "$out/$part/plots"
done
for dir in "$work"/tuned-ablations/*/; do
  name=$(basename "$dir")
  mkdir -p "$out/tuned-ablations/$name"
  cp "$dir/report.md" "$dir/results.csv" "$out/tuned-ablations/$name/"
done

python3 data/study/summarize.py "$out" > "$out/summary.md"
echo "study regenerated in $(( $(date +%s) - start )) s"
