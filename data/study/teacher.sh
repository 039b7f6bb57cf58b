#!/usr/bin/env bash
# Students shown the teacher (docs/study.md, "The planner as a teacher"): on a scenario with the
# elapsed time and the start margins observable, each width regresses the teacher's five values
# (`evasion distill --teacher BUDGET --value-regression`) with DAgger on its own visits: iteration 0
# the teacher's own episodes (labelled once, shared by every width through the labels file), then
# rounds that play the student mixed with the teacher (beta_i = BETA_DECAY^i). Everything is on the
# training half of the seed space: agreement (argmax and within epsilon) on the teacher's states in
# TEST validation-stream episodes, success on VALIDATION other validation-stream episodes.
#
#   data/study/teacher.sh                              # slow-3, widths 64 and 256
#   SCENARIO=slow-4 WIDTHS="64" data/study/teacher.sh
#   LOSS=soft WIDTHS=64 data/study/teacher.sh          # cross-entropy towards softmax(value / 0.05)
#   ITERATIONS=1 EPOCHS=200 SUFFIX=-fit data/study/teacher.sh   # iteration 0 alone, trained longer
#   ITERATIONS=1 EPOCHS=0 WIDTHS=64 SUFFIX=-untrained data/study/teacher.sh   # the floors
#   HEADINGS=8 LOSS=soft WIDTHS=64 data/study/teacher.sh   # students choosing among flee and 8
#       world headings held by the planner's tracker (`distill --headings`), not the five drives
#   TIMED=0 ...                                        # the scenario's own observation
#   HOLD=4 EPISODES=100 LOSS=soft THREADS=2 data/study/teacher.sh   # decisions held 4 steps, as
#       the slow learners hold theirs (`distill --decision-interval`), the teacher valuing each
#       drive held as long; only decision steps are labelled
#
# LOSS=soft trains the same way by cross-entropy towards the teacher's soft targets at temperature
# 0.05 instead; its labels file is its own (the soft targets are made when labelling), so it
# labels its own iteration 0.
#
# One distill process at a time, THREADS threads (1 by default). A stopped run
# continues from its labels file (data/runs/teacher-study/<scenario>/labels.bin, git-ignored).
# Writes data/study/results/teacher-study/<scenario>-<width><tag>.json and prints the table of all
# of them (data/study/teacher_table.py).
set -euo pipefail
cd "$(dirname "$0")/../.."

SCENARIO=${SCENARIO:-slow-3}
WIDTHS=${WIDTHS:-"64 256"}
BUDGET=${BUDGET:-2000}    # per drive: the teacher survives every slow-3 training episode at it
SEED=1                    # fixed in advance
ITERATIONS=${ITERATIONS:-5}
EPISODES=${EPISODES:-25}  # per iteration (a slow episode lasts 400 steps)
EPOCHS=${EPOCHS:-8}
BETA_DECAY=0.5
EPSILON=0.05
LOSS=${LOSS:-values}
case $LOSS in
  values) loss_args=(--value-regression); labels=labels.bin; tag="" ;;
  soft) loss_args=(--soft-temperature 0.05); labels=labels-soft.bin; tag="-soft" ;;
  *) echo "LOSS is values or soft, got $LOSS" >&2; exit 2 ;;
esac
HEADINGS=${HEADINGS:-0}   # 0: the five drives of eq. 20
heading_args=()
if [ "$HEADINGS" != 0 ]; then
  heading_args=(--headings "$HEADINGS"); labels=${labels%.bin}-h$HEADINGS.bin; tag="$tag-h$HEADINGS"
fi
HOLD=${HOLD:-1}           # env steps each decision holds; the teacher values drives held as long
if [ "$HOLD" != 1 ]; then
  labels=${labels%.bin}-k$HOLD-e$EPISODES.bin; tag="$tag-k$HOLD-e$EPISODES"
fi
tag="$tag${SUFFIX:-}"   # names the results of runs with other ITERATIONS or EPOCHS
TEST=${TEST:-6}
VALIDATION=${VALIDATION:-200}
work=data/runs/teacher-study/$SCENARIO
out=data/study/results/teacher-study
mkdir -p "$work" "$out"
# The scenario with the elapsed time and each pursuer's start margin in the observation, or with
# TIMED=0 the scenario as the learners and the shipped policies see it.
TIMED=${TIMED:-1}
if [ "$TIMED" = 1 ]; then
  scenario=$work/$SCENARIO-timed.toml
  sed -e "s/^name = \"$SCENARIO\"/name = \"$SCENARIO-timed\"/" \
      -e 's/^time_aware = false/time_aware = true\nstart_margin = true/' \
      "data/scenarios/$SCENARIO.toml" > "$scenario"
else
  scenario=$SCENARIO
  labels=${labels%.bin}-untimed.bin; tag="$tag-untimed"
fi
cargo build --release --locked
bin=target/release/evasion
THREADS=${THREADS:-1}     # the labels and the student do not depend on it
export RAYON_NUM_THREADS=$THREADS
for width in $WIDTHS; do
  report=$out/$SCENARIO-$width$tag.json
  [ -f "$report" ] && continue
  t0=$(date +%s)
  "$bin" distill --scenario "$scenario" --seed "$SEED" --teacher "$BUDGET" "${loss_args[@]}" \
    ${heading_args[@]+"${heading_args[@]}"} --decision-interval "$HOLD" \
    --beta-decay "$BETA_DECAY" --epsilon "$EPSILON" --hidden "$width,$width" \
    --iterations "$ITERATIONS" --episodes "$EPISODES" --epochs "$EPOCHS" \
    --labels "$work/$labels" --test-episodes "$TEST" --validation-episodes "$VALIDATION" \
    --threads "$THREADS" --json --out "$work/$width-$width$tag.bin" \
    > "$work/$width$tag.json" 2> "$work/$width$tag.log"
  python3 - "$work/$width$tag.json" "$work/$width$tag.log" "$(( $(date +%s) - t0 ))" "$SCENARIO" "$width" "$LOSS" "$EPOCHS" "$ITERATIONS" "$HEADINGS" "$HOLD" "$EPISODES" "$TIMED" > "$report" <<'PY'
import json, re, sys
d = json.load(open(sys.argv[1]))
lines = [l for l in open(sys.argv[2]) if "labelled states" in l]
d["iterations"] = [l.strip() for l in lines]
d["wall_s"] = int(sys.argv[3])
d["scenario"], d["width"], d["loss"] = sys.argv[4], int(sys.argv[5]), sys.argv[6]
d["epochs"], d["iteration_count"], d["headings"] = int(sys.argv[7]), int(sys.argv[8]), int(sys.argv[9])
d["decision_interval"], d["episodes"] = int(sys.argv[10]), int(sys.argv[11])
d["untimed"] = sys.argv[12] == "0"
print(json.dumps(d))
PY
done
python3 data/study/teacher_table.py "$out" > "$out/table.md"
cat "$out/table.md"
