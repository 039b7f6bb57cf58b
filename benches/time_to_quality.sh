#!/usr/bin/env bash
# Time to quality (issue 42, docs/performance.md): wall seconds from a run's start until its
# validation success first reaches 0.60 / 0.75 / 0.85 / 0.90, for evasion's learners, each with
# the tuned preset, and for outside learners on evasion's envs, one run at a time in one sitting.
# Validation is on EPISODES (1000) episodes of the training half every EVERY (250k) env steps, so a
# threshold is not crossed by the noise of a small validation; the seconds include the
# validations' own time, as a user waiting for a good policy spends it. Evasion's are read from
# each run's log.txt (one-second timestamps, from its `started` line to the `validation at env
# step N` line).
#
# Outside learners (LEARNERS may name them): sb3-dqn and sb3-ppo (Stable-Baselines3, defaults, on
# the Gymnasium env) and cleanrl-ppo (CleanRL-style PPO on evasion.VectorEnv), run by
# benches/peers/time_to_quality.py in the venv of `scripts/py-binding-env.sh sb3` (made beforehand;
# without it their rows are skipped with a one-line error) with the extension built in release.
# They get WALL_OUTSIDE (900) wall seconds each instead of a step budget, and are validated on the
# same episodes (evasion.validation_seeds of SEED), greedily, with the same action repeat as the
# tuned preset (4 env steps in the slow regime, 1 in the fast); their "env steps" column is the
# steps reached in the budget, "training s" the wall seconds less the validations'.
#
#   benches/time_to_quality.sh                                   # slow-3 and fast-3, all three
#   SCENARIOS=slow-3 LEARNERS="dqn pqn" benches/time_to_quality.sh
#   LEARNERS="sb3-dqn sb3-ppo cleanrl-ppo" WALL_OUTSIDE=600 benches/time_to_quality.sh
#   STEPS_DQN=300000 EVERY=100000 EPISODES=100 benches/time_to_quality.sh   # a smoke run
#   SCENARIOS=slow-3 LEARNERS=dqn STEPS_DQN=20000000 CONFIG=data/study/dqn-slow-20m.toml \
#     EVERY=1000000 benches/time_to_quality.sh                  # the shipped slow DQN's settings
#   SHIPPED=1 EVERY=1000000 EVERY_QTABLE=10000000 benches/time_to_quality.sh   # every shipped one's
#
# Budgets per learner: STEPS_QTABLE (30M), STEPS_DQN (10M), STEPS_PQN (30M), WALL_OUTSIDE (900 s);
# SHIPPED=1 takes each evasion learner's from data/study/ship.py instead (below); EVERY_QTABLE
# (EVERY) the Q-table's validation interval, whose runs are a billion env steps at the ship's budget;
# SEED (1, a training seed); BUILD=0 uses the release binaries already built. Runs go to OUT (data/runs/time-to-quality, git-ignored), rerun every
# time; the table is printed and written to OUT/table.md, every validation of every row to
# OUT/curves.csv (scenario, learner, wall_s, env_steps, success_rate), which
# benches/peers/time_to_quality_plot.py draws.
set -euo pipefail
cd "$(dirname "$0")/.."
SCENARIOS=${SCENARIOS:-"slow-3 fast-3"}
LEARNERS=${LEARNERS:-"qtable dqn pqn"}
EVERY=${EVERY:-250000} EPISODES=${EPISODES:-1000} SEED=${SEED:-1}
WALL_OUTSIDE=${WALL_OUTSIDE:-900}
OUT=${OUT:-data/runs/time-to-quality}
[ "${BUILD:-1}" = 0 ] || cargo build --release --locked
bin=target/release/evasion
mkdir -p "$OUT"
outside=""
case " $LEARNERS " in *" sb3-"* | *" cleanrl-"*)
  if outside=$(scripts/py-binding-env.sh --existing sb3); then
    # The extension in release beside the package's Python files (as tests/it/python_binding.rs
    # puts the debug one there).
    [ "${BUILD:-1}" = 0 ] || cargo build --release --locked -p evasion-python
    cp target/release/lib_core.so python/evasion/_core.abi3.so.part
    mv python/evasion/_core.abi3.so.part python/evasion/_core.abi3.so
  else
    echo "time_to_quality.sh: no sb3 venv, so no rows for the outside learners (make it with scripts/py-binding-env.sh sb3)" >&2
    outside=""
  fi ;;
esac
# Each evasion run's config: CONFIG (a learner config, a shipped policy's, say:
# data/study/dqn-slow-20m.toml) less its [selection], so that every row is validated alike, every
# EVERY (EVERY_QTABLE for the Q-table) on EPISODES episodes; then EXTRA_CONFIG appended (keys of
# the tuned preset a binary built before them lacks, say).
write_config() {  # FILE LEARNER_CONFIG EVERY
  : > "$1"
  [ -z "$2" ] || awk '/^\[/ { skip = ($0 == "[selection]") } !skip' "$2" >> "$1"
  printf '[selection]\nevery = %s\nepisodes = %s\n' "$3" "$EPISODES" >> "$1"
  [ -z "${EXTRA_CONFIG:-}" ] || cat "$EXTRA_CONFIG" >> "$1"
}
# SHIPPED=1: each evasion learner's budget and config are its shipped policy's on the scenario,
# read from data/study/ship.py's runs, so the rows answer "how long until the shipped settings are
# good" (STEPS_* and CONFIG are then not used).
shipped_run() {  # LEARNER SCENARIO -> "STEPS CONFIG" (CONFIG - for none)
  python3 - "$1" "$2" <<'PY'
import sys
sys.path.insert(0, "data/study")
import ship
run = next((r for r in ship.BY_NAME[sys.argv[1]].runs if r.scenario == sys.argv[2] and r.shipped), None)
if run:
    print(run.steps, run.config or "-")
PY
}
load_before=$(cut -d' ' -f1-3 /proc/loadavg)
rows=()
for sc in $SCENARIOS; do
  for a in $LEARNERS; do
    case $a in
      qtable) steps=${STEPS_QTABLE:-30000000} ;;
      dqn) steps=${STEPS_DQN:-10000000} ;;
      pqn) steps=${STEPS_PQN:-30000000} ;;
      sb3-dqn | sb3-ppo | cleanrl-ppo)
        [ -n "$outside" ] || continue
        dir=$OUT/$sc-$a
        rm -rf "$dir"
        OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONPATH=python "$outside/bin/python" \
          benches/peers/time_to_quality.py --learner "$a" --scenario "$sc" --seed "$SEED" \
          --wall-seconds "$WALL_OUTSIDE" --every "$EVERY" --episodes "$EPISODES" --out "$dir" \
          --quiet
        rows+=("$sc $a wall $dir $EVERY -")
        continue ;;
      *) echo "unknown learner $a" >&2; exit 2 ;;
    esac
    learner_config=${CONFIG:-}
    if [ "${SHIPPED:-0}" = 1 ]; then
      read -r steps learner_config < <(shipped_run "$a" "$sc") || true  # empty when none
      [ -n "$steps" ] || { echo "time_to_quality.sh: data/study/ship.py ships no $a policy on $sc" >&2; exit 2; }
      [ "$learner_config" != - ] || learner_config=""
    fi
    every=$EVERY
    [ "$a" != qtable ] || every=${EVERY_QTABLE:-$EVERY}
    dir=$OUT/$sc-$a
    rm -rf "$dir"
    write_config "$OUT/$sc-$a.toml" "$learner_config" "$every"
    "$bin" train --scenario "$sc" --agent "$a" --preset tuned --seed "$SEED" --steps "$steps" \
      --config "$OUT/$sc-$a.toml" --out "$dir" --quiet > /dev/null 2>&1
    rows+=("$sc $a $steps $dir $every ${learner_config:--}")
  done
done
python3 - "$OUT" "$EPISODES" "$EVERY" "$SEED" "$load_before" "${rows[@]}" <<'PY'
import csv, datetime, json, re, subprocess, sys
out, episodes, every, seed, load_before, rows = (*sys.argv[1:6], sys.argv[6:])
thresholds = (0.60, 0.75, 0.85, 0.90)
stamp = lambda s: datetime.datetime.strptime(s, "%Y%m%dT%H%M%SZ")
# Env steps in millions to three figures, and whole millions from 1000M (not 1e+03M).
millions = lambda n: f"{n / 1e6:.3g}M" if n < 1e9 else f"{n / 1e6:.0f}M"
lines = ["| scenario | learner | env steps | " + " | ".join(f"s to {t:.2f}" for t in thresholds)
         + " | best validation (env step) | training s |",
         "|---|---|---|" + "---|" * len(thresholds) + "---|---|"]
curves = []
outside_budget = None
settings = []  # the rows whose config or validation interval is not the table's
for row in rows:
    sc, learner, steps, folder, row_every, row_config = row.split()
    if row_every != every or row_config != "-":
        settings.append(f"{sc} {learner}: " + (f"{row_config} less its [selection], " if row_config != "-" else "")
                        + f"validated every {int(row_every) / 1e6:g}M")
    checks = []  # (wall s, env step, success)
    if steps == "wall":  # an outside learner: benches/peers/time_to_quality.py's files
        for r in csv.DictReader(open(f"{folder}/validation.csv")):
            checks.append((float(r["wall_s"]), int(r["env_steps"]), float(r["success_rate"])))
        info = json.load(open(f"{folder}/run.json"))
        steps, trained = info["env_steps"], f"{info['training_s']:.1f}"
        outside_budget = info["wall_seconds_budget"]
    else:
        log = open(f"{folder}/log.txt").read().splitlines()
        start = stamp(log[0].split()[0])
        for line in log:
            m = re.match(r"(\S+) validation at env step (\d+): success ([0-9.]+)", line)
            if m:
                checks.append(((stamp(m[1]) - start).total_seconds(), int(m[2]), float(m[3])))
        trained = next(re.search(r"([0-9.]+) s of training", l)[1] for l in log if " finished: " in l)
    curves += [(sc, learner, *c) for c in checks]
    first = [next((f"{s:.0f}" for s, _, r in checks if r >= t), "never") for t in thresholds]
    best = max(checks, key=lambda c: c[2])
    lines.append(f"| {sc} | {learner} | {millions(int(steps))} | " + " | ".join(first)
                 + f" | {best[2]:.3f} ({millions(best[1])}) | {trained} |")
with open(f"{out}/curves.csv", "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["scenario", "learner", "wall_s", "env_steps", "success_rate"])
    w.writerows(curves)
cpu = next((l.split(":", 1)[1].strip() for l in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines() if l.startswith("Model name")), "unknown CPU")
nproc = subprocess.run(["nproc"], capture_output=True, text=True).stdout.strip()
commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
load_after = open("/proc/loadavg").read().split()[:3]
outside = ("" if outside_budget is None else
           f" Outside learners: {outside_budget:g} wall seconds each, library defaults, the same "
           "validation episodes and action repeat; their training s excludes validation.")
lines += ["", f"The tuned preset, training seed {seed}, {episodes} validation episodes (training half) every "
          f"{int(every) / 1e6:g}M env steps, one run at a time; {cpu}, {nproc} cores, load average "
          f"{load_before} before and {' '.join(load_after)} after; code {commit}.{outside}"]
if settings:
    lines.append("Rows with settings of their own: " + "; ".join(settings) + ".")
open(f"{out}/table.md", "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
PY
