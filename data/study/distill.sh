#!/usr/bin/env bash
# What a network can hold of the planner (docs/study.md, "Distilling the planner"): per scenario,
# the planner as a teacher labels at least MIN_LABELS states, from its own episodes and from
# DAgger rounds on each student's own visits (`evasion distill --teacher --labels`). The teacher
# values every drive from the state alone (BUDGET simulated steps per drive, no early stop), each
# drive held for the student's decision interval; the students learn its soft targets
# (softmax(value / 0.05)) and hold each decision as long, and DAgger mixes in the teacher's action
# with probability 0.5^i in round i. A 256-256 student starts from the 64-64 one's iteration 0
# (the teacher's own episodes, read from the labels file) and labels its own rounds, as many
# iterations as the 64-64 one. Each student is measured by its agreement with the teacher on the
# teacher's states in 100 held-out episodes, by its success on 1000 held-out episodes (`evasion
# eval`, seed base 2000000, beside the shipped DQN and flee), and on 500 validation episodes of
# the training half, which alone chooses the one shipped as policies/<scenario>-distilled.bin.
#
#   data/study/distill.sh                         # slow-3 and slow-4 from nothing: about 3 h on 2 cores
#   SCENARIOS="slow-3" data/study/distill.sh      # one scenario
#   OBSERVE=timed WIDTHS=256 SCENARIOS="slow-4" data/study/distill.sh
#       # the students observe the elapsed time and each pursuer's start margin as well
#       # (`observation.time_aware`, `observation.start_margin`): the same game under the
#       # scenario's own name, in data/runs/distill-study/<scenario>-timed and
#       # results/distill-study/<scenario>-timed-<width>.json; not shipped by this script
#   TEMPERATURE=0.02 WIDTHS=64 SCENARIOS="slow-4" data/study/distill.sh
#       # sharper soft targets, in <scenario>-t0.02 (and -timed-t0.02 with OBSERVE=timed)
#
# A stopped run continues where it stopped (labels are kept after every DAgger iteration in
# data/runs/distill-study/<scenario>/labels.bin, git-ignored). Writes
# data/study/results/distill-study/{<scenario>-<width>.json,table.md}.
set -euo pipefail
cd "$(dirname "$0")/../.."

SCENARIOS=${SCENARIOS:-"fast-3 fast-4 slow-3 slow-4"}
OBSERVE=${OBSERVE:-own}   # own: the scenario's observation; timed: with time and start margins
WIDTHS=${WIDTHS:-"64 256"}  # the first grows the labels to MIN_LABELS, the rest as many iterations
BUDGET=${BUDGET:-2000}    # per drive: the teacher survives every slow training episode at it
TEMPERATURE=${TEMPERATURE:-0.05}  # soft targets, on the teacher's 0-2 scale
BETA_DECAY=0.5
SEED=1                    # fixed in advance
ITERATIONS=6    # at least: iteration 0 plays the teacher, then DAgger rounds until MIN_LABELS
MIN_LABELS=${MIN_LABELS:-1000000}
EPOCHS=8        # passes over the data after each iteration
TEST=100        # held-out episodes whose teacher states measure agreement
VALIDATION=500  # training-half episodes that choose the shipped student
EVAL=1000
BASE=2000000
# The decision interval, chosen on slow-3 training-half episodes (docs/study.md, "Held
# decisions"), and episodes per iteration (a slow episode lasts 400 steps, so 25 decisions at 16;
# a fast one about 200-250 steps).
hold_of() { case $1 in fast-*) echo "${FAST_HOLD:-8}" ;; *) echo 16 ;; esac; }
episodes_of() { case $1 in fast-*) echo 1000 ;; *) echo 2000 ;; esac; }
work=data/runs/distill-study
out=data/study/results/distill-study
version=$(data/study/code_version.sh)
cargo build --release --locked
bin=target/release/evasion
mkdir -p "$work" "$out"
start=$(date +%s)
made=0  # reports written by this invocation
for name in $SCENARIOS; do
  s=$name; scenario=$name
  if [ "$OBSERVE" = timed ]; then
    s=$name-timed
    mkdir -p "$work/$s"
    scenario=$work/$s/scenario.toml
    sed -e 's/^time_aware = false/time_aware = true\nstart_margin = true/' \
      "data/scenarios/$name.toml" > "$scenario"
    grep -q '^start_margin = true' "$scenario"
  fi
  # Another temperature is another set of labels (the soft targets are made while labelling).
  [ "$TEMPERATURE" = 0.05 ] || s=$s-t$TEMPERATURE
  mkdir -p "$work/$s"
  [ -f "$out/$s-flee.json" ] || "$bin" eval --policy flee --scenario "$scenario" --episodes "$EVAL" --seed-base "$BASE" --json > "$out/$s-flee.json"
  # The ceiling: the default planner on the test episodes.
  [ -f "$out/$s-planner.json" ] || "$bin" eval --policy planner --scenario "$scenario" --episodes "$TEST" --seed-base "$BASE" --json > "$out/$s-planner.json"
  hold=$(hold_of "$s")
  first=${WIDTHS%% *}
  for width in $WIDTHS; do
    policy="$work/$s/$width-$width.bin"
    report="$out/$s-$width.json"
    [ -f "$report" ] && continue
    made=1
    t0=$(date +%s)
    distill() {
      "$bin" distill --scenario "$scenario" --seed "$SEED" --teacher "$BUDGET" --decision-interval "$hold" \
        --soft-temperature "$TEMPERATURE" --beta-decay "$BETA_DECAY" \
        --hidden "$width,$width" --iterations "$1" --episodes "$(episodes_of "$s")" --epochs "$EPOCHS" \
        --labels "$work/$s/labels.bin" --test-episodes "$TEST" --test-seed-base "$BASE" \
        --validation-episodes "$VALIDATION" --json --out "$policy" \
        > "$work/$s/$width.json" 2> "$work/$s/$width.log"
    }
    samples() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["samples"])' "$work/$s/$width.json"; }
    if [ "$width" = "$first" ]; then
      # The first student's DAgger rounds label; one more iteration until there are MIN_LABELS
      # (each run reads the iterations the labels file holds and labels only the next).
      iterations=${ITERATIONS}
      [ -f "$work/$s/iterations" ] && iterations=$(cat "$work/$s/iterations")
      distill "$iterations"
      while [ "$(samples)" -lt "$MIN_LABELS" ]; do
        # As many more iterations as the last one's labels say are missing.
        more=$(python3 -c 'import json,re,sys
log = [l for l in open(sys.argv[1]) if l.startswith("iteration")]
n = [int(re.search(r"(\d+) labelled states", l).group(1)) for l in log]
last = n[-1] - (n[-2] if len(n) > 1 else 0)
print(max(1, -(-(int(sys.argv[2]) - n[-1]) // last)))' "$work/$s/$width.log" "$MIN_LABELS")
        iterations=$((iterations + more))
        distill "$iterations"
      done
      echo "$iterations" > "$work/$s/iterations"
    else
      # Another width: the same iteration 0, then as many DAgger rounds of its own.
      distill "$(cat "$work/$s/iterations")"
    fi
    eval_json=$("$bin" eval --policy "$policy" --scenario "$scenario" --episodes "$EVAL" --seed-base "$BASE" --json)
    python3 - "$work/$s/$width.json" "$work/$s/$width.log" "$eval_json" "$(( $(date +%s) - t0 ))" "$version" "$BUDGET" "$hold" > "$report" <<'PY'
import json, re, sys
d = json.load(open(sys.argv[1]))
last = [l for l in open(sys.argv[2]) if l.startswith("iteration")][-1]
d["train_agreement"] = float(re.search(r"agreement ([0-9.]+)", last).group(1))
d["iterations"] = int(re.match(r"iteration (\d+)", last).group(1)) + 1
d["evaluation"] = json.loads(sys.argv[3])
d["wall_s"] = int(sys.argv[4])
d["code_version"] = sys.argv[5]  # the code that trained it, for its sidecar
d["teacher_budget"], d["decision_interval"] = int(sys.argv[6]), int(sys.argv[7])
print(json.dumps(d))
PY
  done
done
# The timed students and other temperatures are measurements beside the table's rows, not shipped.
[ "$OBSERVE" = timed ] || [ "$TEMPERATURE" != 0.05 ] && exit 0
# With every report kept, the table (and its footer's times and code) stays the one that made them.
if [ "$made" = 1 ] || [ ! -f "$out/table.md" ]; then
# Every scenario with reports, whichever this invocation ran.
ALL="fast-3 fast-4 slow-3 slow-4"
python3 data/study/distill_table.py "$out" $ALL > "$out/table.md"
{
  echo
  echo "Teacher: $BUDGET simulated steps per drive, each drive held for the student's decision interval; soft targets at"
  echo "$TEMPERATURE; seed $SEED; DAgger (beta $BETA_DECAY^i) on each student's own visits until at least $MIN_LABELS labels (iteration 0 the"
  echo "teacher's own episodes, shared), $EPOCHS epochs after each iteration. Agreement on the teacher's states in $TEST held-out"
  echo "episodes; success on $EVAL held-out episodes (seed base $BASE); validation on $VALIDATION training-half episodes."
  walls=$(for s in $ALL; do for w in 64 256; do python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["wall_s"])' "$out/$s-$w.json"; done; done | python3 -c 'import sys; print(sum(int(x) for x in sys.stdin))')
  echo "Produced by data/study/distill.sh: the students' runs took $walls s in all (each one's wall_s in its JSON),"
  echo "this invocation ($SCENARIOS) $(( $(date +%s) - start )) s on $(nproc) cores; code $version. Rows whose expert is the planner"
  echo "are reports of the protocol before the teacher (data/study/distill.sh before it labelled with the teacher), kept"
  echo "until their scenario is distilled again."
} >> "$out/table.md"
fi
# Ship the student that did better on the validation episodes (ties: the smaller).
for s in $SCENARIOS; do
  best=$(python3 -c 'import json,sys; a,b=(json.load(open(f)) for f in sys.argv[1:]); print(256 if b["validation_success"] > a["validation_success"] else 64)' "$out/$s-64.json" "$out/$s-256.json")
  if [ ! -f "$work/$s/$best-$best.bin" ]; then
    # Every report was kept, but its students' run folder is on another machine: the shipped
    # student and its sidecar are the ones those reports describe, so they stay as they are.
    echo "distill.sh: $s: $work/$s/$best-$best.bin is not here; policies/$s-distilled.bin kept" >&2
    continue
  fi
  cp "$work/$s/$best-$best.bin" "policies/$s-distilled.bin"
  python3 - "$out/$s-$best.json" "$s" "$best" "$BUDGET" "$(hold_of "$s")" "$TEMPERATURE" "$BETA_DECAY" "$SEED" "$(cat "$work/$s/iterations")" "$(episodes_of "$s")" "$EPOCHS" > "policies/$s-distilled.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
s, w, budget, hold, temperature, beta, seed, iterations, episodes, epochs = sys.argv[2:]
print(json.dumps({
    "policy": f"policies/{s}-distilled.bin",
    "what": "an imitation of the planner as a teacher, which knows the pursuers' law, by DAgger: not a learner from reward",
    "trained_by": f"evasion distill --scenario {s} --seed {seed} --teacher {budget} --decision-interval {hold} "
                  f"--soft-temperature {temperature} --beta-decay {beta} --hidden {w},{w} --iterations {iterations} "
                  f"--episodes {episodes} --epochs {epochs} --labels LABELS (data/study/distill.sh)",
    "scenario_trained_on": s,
    "hidden": [int(w), int(w)],
    "decision_interval": int(hold),
    "labelled_states": d["samples"],
    "code_version": d["code_version"],
    "selected_by": "the 64-64 or 256-256 student with the higher success on 500 validation episodes of the training half",
    "validation_success": d["validation_success"],
    "test_agreement": d["test"]["agreement"]["argmax"],
    "evaluation": d["evaluation"],
}, indent=2))
PY
done
cat "$out/table.md"
