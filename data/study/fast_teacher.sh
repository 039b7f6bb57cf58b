#!/usr/bin/env bash
# The fast teacher against the planner on the same fast-3 training episodes (docs/study.md,
# "Distilling the planner"): the default planner, the teacher at two budgets per drive (held 8
# steps, as the fast students hold their decisions), and the planner at the old protocol's budget
# playing its committed plan and deciding afresh. Each agent's success on the first EPISODES
# training-stream episodes of seed 1 (where settings may be chosen; no held-out episode is played).
#
#   data/study/fast_teacher.sh                 # 1000 episodes: about 25 min on 2 cores
#   EPISODES=100 data/study/fast_teacher.sh    # the first screen's size
#
# Writes data/study/results/fast-teacher/e<EPISODES>/{<agent>.log,table.md}.
set -euo pipefail
cd "$(dirname "$0")/../.."
EPISODES=${EPISODES:-1000}
SCENARIO=fast-3
SEED=1
HOLD=8
out=data/study/results/fast-teacher/e$EPISODES
mkdir -p "$out"
cargo build --release --locked --example teacher
bin=target/release/evasion
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
start=$(date +%s)
[ -f "$out/planner.log" ] || target/release/examples/teacher "$SCENARIO" "$EPISODES" planner --train "$SEED" > "$out/planner.log"
# Iteration 0 of a distillation is the expert's own play of the first EPISODES training episodes.
expert() {
  local name=$1; shift
  [ -f "$out/$name.log" ] && return
  "$bin" distill --scenario "$SCENARIO" --seed "$SEED" --iterations 1 --episodes "$EPISODES" \
    --out "$scratch/$name.bin" "$@" 2> "$out/$name.log" > /dev/null
}
for budget in 2000 10000; do
  expert "teacher-$budget-k$HOLD" --teacher "$budget" --decision-interval "$HOLD" --soft-temperature 0.05
done
expert planner-2000-20000-stateful --budget 2000 --heavy-budget 20000
expert planner-2000-20000-stateless --budget 2000 --heavy-budget 20000 --stateless
python3 - "$out" "$EPISODES" "$(( $(date +%s) - start ))" "$(nproc)" > "$out/table.md" <<'PY'
import math, re, sys
out, episodes, wall, cores = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
def wilson(p, n, z=1.959964):
    c = p + z * z / (2 * n); h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)); d = 1 + z * z / n
    return (c - h) / d, (c + h) / d
rows = [("planner (default)", "planner")]
rows += [(f"teacher, {b:,} per drive, held 8", f"teacher-{b}-k8") for b in (2000, 10000)]
rows += [("planner at 2,000 (20,000 until step 40), committed", "planner-2000-20000-stateful"),
         ("planner at 2,000 (20,000 until step 40), afresh each step", "planner-2000-20000-stateless")]
print(f"| agent, {episodes} fast-3 training episodes (seed 1) | success | 95% interval |")
print("|---|---|---|")
for name, f in rows:
    text = open(f"{out}/{f}.log").read()
    if f == "planner":
        p = float(re.search(r"\| planner \(default\) \| ([0-9.]+) \|", text).group(1))
    else:
        p = float(re.search(r"iteration 0: .* episodes played ([0-9.]+) success", text).group(1))
    lo, hi = wilson(p, episodes)
    print(f"| {name} | {p:.3f} | {lo:.3f}-{hi:.3f} |")
print()
print(f"Produced by data/study/fast_teacher.sh (EPISODES={episodes}): {wall} s on {cores} cores.")
PY
cat "$out/table.md"
