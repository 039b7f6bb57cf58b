#!/usr/bin/env bash
# The DQN retuned on the corrected objective (docs/study.md, "The learners retuned"): the sweep's
# protocol (`evasion compare`, each config over the paper preset, 3M env steps, 200 episodes at
# seed base 500000, the sweep's own) with 3 seeds per cell instead of 2.
#
#   data/study/retune/retune.sh             # every cell, about 60 min on 2 cores
#   data/study/retune/retune.sh s2 f1       # only these
#
# A cell's compare folder is data/runs/retune/<cell> (git-ignored), kept and reused; its per-run
# rows are copied to data/study/results/retune/<cell>.csv and the table of every cell measured
# so far is written to data/study/results/retune/table.md.
set -euo pipefail
cd "$(dirname "$0")/../../.."
here=data/study/retune
work=data/runs/retune
out=data/study/results/retune
STEPS=${STEPS:-3000000}
cargo build --release --locked
bin=target/release/evasion
mkdir -p "$work" "$out"
nobias="data/study/bias/fast-3-no-bias.toml data/study/bias/fast-4-no-bias.toml"
# name  config  scenarios...
cells=(
  "s0 s0 slow-3"
  "s1 s1 slow-3"
  "s2 s2 slow-3"
  "s3 s3 slow-3"
  "s4 s4 slow-3"
  "s5 s5 slow-3"
  "s6 s6 slow-3"
  "s7 s7 slow-3"
  "s8 s8 slow-3"
  "s9 s9 slow-3"
  "s10 s10 slow-3"
  "s11 s11 slow-3"
  "f0 f0 fast-3 fast-4"
  "f1 f0 $nobias"
  "f2 f2 fast-3 fast-4"
  "f3 f3 fast-3 fast-4"
  "f4 f4 fast-3 fast-4"
)
for cell in "${cells[@]}"; do
  read -r name cfg scenarios <<<"$cell"
  if [ $# -gt 0 ] && [[ ! " $* " =~ " $name " ]]; then continue; fi
  [ -f "$out/$name.csv" ] && continue
  rm -rf "${work:?}/$name"
  # shellcheck disable=SC2086
  "$bin" compare --scenarios $scenarios --agents dqn --seeds 3 --steps "$STEPS" \
    --eval-episodes 200 --seed-base 500000 --jobs 2 --preset paper --config "$here/$cfg.toml" \
    --out "$work/$name" --quiet > /dev/null
  cp "$work/$name/results.csv" "$out/$name.csv"
done
python3 - "$here" "$out" "${cells[@]}" > "$out/table.md" <<'PY'
import csv, os, statistics, sys
here, out, cells = sys.argv[1], sys.argv[2], sys.argv[3:]
print("| cell | setting | scenario | seed 0 / 1 / 2 | mean | train s per run |")
print("|---|---|---|---|---|---|")
for cell in cells:
    name, cfg = cell.split()[:2]
    path = f"{out}/{name}.csv"
    if not os.path.exists(path):
        continue
    setting = open(f"{here}/{cfg}.toml").readline().removeprefix("#").strip().removesuffix(".")
    if name != cfg:
        setting = f"{cfg} with no per-step bias (reward.bias = 0)"
    rows = list(csv.DictReader(open(path)))
    for scenario in dict.fromkeys(r["scenario"] for r in rows):
        runs = sorted((r for r in rows if r["scenario"] == scenario), key=lambda r: int(r["seed"]))
        rates = [float(r["success_rate"]) for r in runs]
        wall = statistics.mean(float(r["train_wall_s"]) for r in runs)
        print(f"| {name} | {setting} | {scenario} | {' / '.join('%.3f' % x for x in rates)} | "
              f"{statistics.mean(rates):.3f} | {wall:.0f} |")
PY
{
  echo
  echo "DQN, each config over the paper preset, $STEPS env steps per run, seeds 0-2; success on 200"
  echo "episodes at seed base 500000 (the sweep's). Produced by data/study/retune/retune.sh on $(nproc) cores,"
  echo "two runs at a time, code $(git rev-parse --short HEAD)."
} >> "$out/table.md"
cat "$out/table.md"
