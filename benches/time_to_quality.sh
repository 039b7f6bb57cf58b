#!/usr/bin/env bash
# Time to quality (issue 42, docs/performance.md): wall seconds from a run's start until its
# validation success first reaches 0.60 / 0.75 / 0.85 / 0.90, for evasion's learners, each with
# the tuned preset, one run at a time in one sitting. Validation is on EPISODES (1000) episodes
# of the training half every EVERY (250k) env steps, so a threshold is not crossed by the noise of
# a small validation; the seconds are read from each run's log.txt (one-second timestamps, from
# its `started` line to the `validation at env step N` line) and include the validations' own
# time, as a user waiting for a good policy spends it.
#
#   benches/time_to_quality.sh                                   # slow-3 and fast-3, all three
#   SCENARIOS=slow-3 LEARNERS="dqn pqn" benches/time_to_quality.sh
#   STEPS_DQN=300000 EVERY=100000 EPISODES=100 benches/time_to_quality.sh   # a smoke run
#
# Budgets per learner: STEPS_QTABLE (30M), STEPS_DQN (10M), STEPS_PQN (30M); SEED (1, a
# training seed). Runs go to OUT (data/runs/time-to-quality, git-ignored), rerun every time;
# the table is printed and written to OUT/table.md. Outside learners (SB3, CleanRL-style PPO on
# the peer virtualenv of benches/peers/) are not part of this script yet.
set -euo pipefail
cd "$(dirname "$0")/.."
SCENARIOS=${SCENARIOS:-"slow-3 fast-3"}
LEARNERS=${LEARNERS:-"qtable dqn pqn"}
EVERY=${EVERY:-250000} EPISODES=${EPISODES:-1000} SEED=${SEED:-1}
OUT=${OUT:-data/runs/time-to-quality}
cargo build --release --locked
bin=target/release/evasion
mkdir -p "$OUT"
config=$OUT/selection.toml
printf '[selection]\nevery = %s\nepisodes = %s\n' "$EVERY" "$EPISODES" > "$config"
load_before=$(cut -d' ' -f1-3 /proc/loadavg)
rows=()
for sc in $SCENARIOS; do
  for a in $LEARNERS; do
    case $a in
      qtable) steps=${STEPS_QTABLE:-30000000} ;;
      dqn) steps=${STEPS_DQN:-10000000} ;;
      pqn) steps=${STEPS_PQN:-30000000} ;;
      *) echo "unknown learner $a" >&2; exit 2 ;;
    esac
    dir=$OUT/$sc-$a
    rm -rf "$dir"
    "$bin" train --scenario "$sc" --agent "$a" --preset tuned --seed "$SEED" --steps "$steps" \
      --config "$config" --out "$dir" --quiet > /dev/null 2>&1
    rows+=("$sc $a $steps $dir")
  done
done
python3 - "$OUT/table.md" "$EPISODES" "$EVERY" "$SEED" "$load_before" "${rows[@]}" <<'PY'
import datetime, re, subprocess, sys
out, episodes, every, seed, load_before, rows = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5], sys.argv[6:]
thresholds = (0.60, 0.75, 0.85, 0.90)
stamp = lambda s: datetime.datetime.strptime(s, "%Y%m%dT%H%M%SZ")
lines = ["| scenario | learner | env steps | " + " | ".join(f"s to {t:.2f}" for t in thresholds)
         + " | best validation (env step) | training s |",
         "|---|---|---|" + "---|" * len(thresholds) + "---|---|"]
for row in rows:
    sc, learner, steps, folder = row.split()
    log = open(f"{folder}/log.txt").read().splitlines()
    start = stamp(log[0].split()[0])
    checks = []
    for line in log:
        m = re.match(r"(\S+) validation at env step (\d+): success ([0-9.]+)", line)
        if m:
            checks.append(((stamp(m[1]) - start).total_seconds(), int(m[2]), float(m[3])))
    first = [next((f"{s:.0f}" for s, _, r in checks if r >= t), "never") for t in thresholds]
    best = max(checks, key=lambda c: c[2])
    trained = next(re.search(r"([0-9.]+) s of training", l)[1] for l in log if " finished: " in l)
    lines.append(f"| {sc} | {learner} | {int(steps) / 1e6:g}M | " + " | ".join(first)
                 + f" | {best[2]:.3f} ({best[1] / 1e6:g}M) | {trained} |")
cpu = next((l.split(":", 1)[1].strip() for l in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines() if l.startswith("Model name")), "unknown CPU")
nproc = subprocess.run(["nproc"], capture_output=True, text=True).stdout.strip()
commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
load_after = open("/proc/loadavg").read().split()[:3]
lines += ["", f"The tuned preset, training seed {seed}, {episodes} validation episodes (training half) every "
          f"{int(every) / 1e6:g}M env steps, one run at a time; {cpu}, {nproc} cores, load average "
          f"{load_before} before and {' '.join(load_after)} after; code {commit}."]
open(out, "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
PY
