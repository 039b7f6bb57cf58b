#!/usr/bin/env bash
# What a network can hold of the planner (docs/study.md, "Distilling the planner"): per scenario,
# the stateless expert labels at least 1M states, from its own episodes and from DAgger rounds on
# a 64-64 student's states (`evasion distill --labels`); a 256-256 student then starts from the
# same iteration 0 (the expert's own episodes, read from the labels file) and labels its own
# DAgger rounds, as many iterations as the 64-64 one. (The results in
# data/study/results/distill-study/ predate this: there the 256-256 student relearned the 64-64
# student's states.) Each student is measured by its agreement with the
# expert on the expert's states in 100 held-out episodes, by its success on 1000 held-out episodes
# (`evasion eval`, seed base 2000000, beside the shipped DQN and flee), and on 500 validation
# episodes of the training half, which alone chooses the one shipped as
# policies/<scenario>-distilled.bin.
#
#   data/study/distill.sh                         # about 2 h 40 min on 2 cores here (slow-4 alone 45 min)
#   SCENARIOS="fast-3" data/study/distill.sh      # one scenario
#
# A stopped run continues where it stopped (labels are kept after every DAgger iteration in
# data/runs/distill-study/<scenario>/labels.bin, git-ignored). Writes
# data/study/results/distill-study/{<scenario>-<width>.json,table.md}.
set -euo pipefail
cd "$(dirname "$0")/../.."

SCENARIOS=${SCENARIOS:-"fast-3 fast-4 slow-3 slow-4"}
# The expert: the candidate search at budget 2,000 (heavy 20,000), 2-3 ms of one core per label
# here; the default budget costs 12-18 ms, which would make 1M labels per scenario a day's work.
# Its own success is in the table beside the default planner's.
BUDGET=${BUDGET:-2000}
HEAVY=$((BUDGET * 10))
SEED=1          # fixed in advance
ITERATIONS=8    # at least: iteration 0 plays the expert, then DAgger rounds until MIN_LABELS
MIN_LABELS=1000000
EPOCHS=4        # passes over the data after each iteration
TEST=100        # held-out episodes whose expert states measure agreement
VALIDATION=500  # training-half episodes that choose the shipped student
EVAL=1000
BASE=2000000
# Episodes per iteration (a fast episode lasts about 200-250 steps, a slow one up to 400).
episodes_of() { case $1 in fast-*) echo 520 ;; *) echo 330 ;; esac; }
work=data/runs/distill-study
out=data/study/results/distill-study
version=$(data/study/code_version.sh)
cargo build --release --locked
bin=target/release/evasion
mkdir -p "$work" "$out"
start=$(date +%s)
made=0  # reports written by this invocation
for s in $SCENARIOS; do
  mkdir -p "$work/$s"
  [ -f "$out/$s-flee.json" ] || "$bin" eval --policy flee --scenario "$s" --episodes "$EVAL" --seed-base "$BASE" --json > "$out/$s-flee.json"
  # The ceiling: the default planner on the test episodes.
  [ -f "$out/$s-planner.json" ] || "$bin" eval --policy planner --scenario "$s" --episodes "$TEST" --seed-base "$BASE" --json > "$out/$s-planner.json"
  for width in 64 256; do
    policy="$work/$s/$width-$width.bin"
    report="$out/$s-$width.json"
    [ -f "$report" ] && continue
    made=1
    t0=$(date +%s)
    distill() {
      "$bin" distill --scenario "$s" --seed "$SEED" --stateless --budget "$BUDGET" --heavy-budget "$HEAVY" \
        --hidden "$width,$width" --iterations "$1" --episodes "$(episodes_of "$s")" --epochs "$EPOCHS" \
        --labels "$work/$s/labels.bin" --test-episodes "$TEST" --test-seed-base "$BASE" \
        --validation-episodes "$VALIDATION" --json --out "$policy" \
        > "$work/$s/$width.json" 2> "$work/$s/$width.log"
    }
    samples() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["samples"])' "$work/$s/$width.json"; }
    if [ "$width" = 64 ]; then
      # The 64-64 student's DAgger rounds label; one more iteration until there are 1M labels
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
      # The 256-256 student: the same iteration 0, then its own DAgger rounds.
      distill "$(cat "$work/$s/iterations")"
    fi
    eval_json=$("$bin" eval --policy "$policy" --scenario "$s" --episodes "$EVAL" --seed-base "$BASE" --json)
    python3 - "$work/$s/$width.json" "$work/$s/$width.log" "$eval_json" "$(( $(date +%s) - t0 ))" "$version" > "$report" <<'PY'
import json, re, sys
d = json.load(open(sys.argv[1]))
last = [l for l in open(sys.argv[2]) if l.startswith("iteration")][-1]
d["train_agreement"] = float(re.search(r"agreement ([0-9.]+)", last).group(1))
d["iterations"] = int(re.match(r"iteration (\d+)", last).group(1)) + 1
d["evaluation"] = json.loads(sys.argv[3])
d["wall_s"] = int(sys.argv[4])
d["code_version"] = sys.argv[5]  # the code that trained it, for its sidecar
print(json.dumps(d))
PY
  done
done
# With every report kept, the table (and its footer's times and code) stays the one that made them.
if [ "$made" = 1 ] || [ ! -f "$out/table.md" ]; then
python3 data/study/distill_table.py "$out" $SCENARIOS > "$out/table.md"
{
  echo
  echo "Expert: the stateless candidate search at budget $BUDGET (heavy $HEAVY); seed $SEED; DAgger on the 64-64"
  echo "student until $MIN_LABELS labels (iteration 0 the expert's own episodes), $EPOCHS epochs after each iteration. Agreement on the expert's states in $TEST held-out"
  echo "episodes; success on $EVAL held-out episodes (seed base $BASE); validation on $VALIDATION training-half episodes."
  walls=$(for s in $SCENARIOS; do for w in 64 256; do python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["wall_s"])' "$out/$s-$w.json"; done; done | python3 -c 'import sys; print(sum(int(x) for x in sys.stdin))')
  echo "Produced by data/study/distill.sh: the students' runs took $walls s in all (each one's wall_s in its JSON; up to three"
  echo "processes shared $(nproc) cores), this invocation $(( $(date +%s) - start )) s; code $version."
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
  python3 - "$out/$s-$best.json" "$s" "$best" "$BUDGET" "$HEAVY" "$SEED" "$(cat "$work/$s/iterations")" "$(episodes_of "$s")" "$EPOCHS" > "policies/$s-distilled.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
s, w, budget, heavy, seed, iterations, episodes, epochs = sys.argv[2:]
version = d["code_version"]
print(json.dumps({
    "policy": f"policies/{s}-distilled.bin",
    "what": "an imitation of the planner, which knows the pursuers' law, by DAgger: not a learner from reward",
    "trained_by": f"evasion distill --scenario {s} --seed {seed} --stateless --budget {budget} --heavy-budget {heavy} "
                  f"--hidden {w},{w} --iterations {iterations} --episodes {episodes} --epochs {epochs} --labels LABELS "
                  f"(data/study/distill.sh)",
    "scenario_trained_on": s,
    "hidden": [int(w), int(w)],
    "labelled_states": d["samples"],
    "code_version": version,
    "selected_by": "the 64-64 or 256-256 student with the higher success on 500 validation episodes of the training half",
    "validation_success": d["validation_success"],
    "test_agreement": d["test"]["agreement"]["argmax"] if isinstance(d["test"]["agreement"], dict) else d["test"]["agreement"],
    "evaluation": d["evaluation"],
}, indent=2))
PY
done
cat "$out/table.md"
