#!/usr/bin/env bash
# Wall time per env step of the DQN at the replay ratios of data/study/retune/dqn-*.toml (updates
# per env step = 1 / train_every, each of batch_size transitions): each cell trains SCENARIO
# (slow-3) from seed 1 for STEPS env steps (200k) with the tuned preset and the cell's [dqn] table,
# validation out of the way (one 10-episode check at the end), REPEATS (3) times, one run at a
# time on one thread, interleaved (every cell once, then again) so that the machine's load falls
# on all of them alike.
#
#   data/study/retune/dqn-speed.sh
#   CELLS="tuned w256-te32-b128" STEPS=200000 REPEATS=1 data/study/retune/dqn-speed.sh
#
# Runs go to data/runs/retune-dqn/speed/ (git-ignored, replaced); the table, each cell's median
# training seconds (log.txt) and env steps/s, to data/study/results/retune/dqn-speed-<scenario>/.
set -euo pipefail
cd "$(dirname "$0")/../../.."
s=${SCENARIO:-slow-3}
here=data/study/retune
CELLS=${CELLS:-"tuned w256 w256-te16 w256-te32 w256-ln-te32 w256-te32-b128 w256-te64-b256 w256-ln-te32-b128 w256-ln-te32-b128-envs8"}
STEPS=${STEPS:-200000}
REPEATS=${REPEATS:-3}
work=data/runs/retune-dqn/speed
out=data/study/results/retune/dqn-speed-$s
cargo build --release --locked
mkdir -p "$work" "$out"
for r in $(seq "$REPEATS"); do
  for c in $CELLS; do
    config=$work/$c.toml
    # The cell's [dqn] table, then a selection that stays out of the way.
    { sed '/^\[selection\]/,$d' "$here/dqn-$c.toml"
      printf '[selection]\nevery = 1000000000\nepisodes = 10\n'; } > "$config"
    rm -rf "$work/$c-$r"
    RAYON_NUM_THREADS=1 target/release/evasion train --scenario "$s" --agent dqn --preset tuned \
      --seed 1 --steps "$STEPS" --config "$config" --out "$work/$c-$r" --quiet > /dev/null
    echo "$c $r $(sed -n 's/.* finished: .*, \([0-9.]*\) s of training.*/\1/p' "$work/$c-$r/log.txt")"
  done
done | tee "$out/runs.txt"
python3 - "$here" "$out/runs.txt" "$STEPS" > "$out/table.md" <<'PY'
import re, statistics, sys, tomllib
here, runs, steps = sys.argv[1], sys.argv[2], int(sys.argv[3])
seconds = {}
for line in open(runs):
    cell, _, s = line.split()
    seconds.setdefault(cell, []).append(float(s))
def what(cell):
    if cell == "tuned":
        return "the tuned preset on 64-64, an update of 64 every 4 env steps"
    first = open(f"{here}/dqn-{cell}.toml").readline()
    return re.sub(r"^# DQN tuned with (.*)\.$", r"\1", first.strip())
def samples(cell):
    # Replayed transitions per env step, batch_size / train_every (every cell names train_every; batch 64 unless it says).
    dqn = tomllib.load(open(f"{here}/dqn-{cell}.toml", "rb")).get("dqn", {})
    return dqn.get("batch_size", 64) / dqn.get("train_every", 4)
base = statistics.median(seconds["tuned"]) if "tuned" in seconds else None
print("| cell | setting | replayed transitions per env step | training seconds per run | median | env steps/s (median) | against tuned |")
print("|---|---|---|---|---|---|---|")
for cell, s in seconds.items():
    m = statistics.median(s)
    ratio = f"{m / base:.2f}x" if base else ""
    print(f"| {cell} | {what(cell)} | {samples(cell):g} | {' / '.join('%.1f' % x for x in s)} | {m:.1f} | {steps / m:,.0f} | {ratio} |")
PY
{
  echo
  echo "The DQN on $s (data/study/retune/dqn-speed.sh), $STEPS env steps per run from seed 1, $REPEATS"
  echo "runs a cell interleaved, one at a time on one thread; $(nproc) cores ($(sed -n 's/^model name\s*: //p' /proc/cpuinfo | head -1)),"
  echo "shared with other work, load average $(cut -d' ' -f1-3 /proc/loadavg) at the end; code $(git rev-parse --short HEAD)."
} >> "$out/table.md"
cat "$out/table.md"
