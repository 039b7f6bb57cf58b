#!/usr/bin/env bash
# What decides the fast task, observed (docs/study.md, "The fast bias"): PQN (tuned preset, omega
# 0.9, snapshot on 1000 validation episodes every 2.5M env steps) on SCENARIO with d = 0, without
# and with `observation.time_aware` + `observation.start_margin`, on training seeds 1-3; the cells
# without are data/study/bias.sh's (OMEGA=0.9), rerun here only if missing.
#
#   data/study/observe.sh                     # fast-3, 6 runs of 30M env steps, 2 at a time
#   SCENARIO=fast-4 data/study/observe.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
STEPS=${STEPS:-30000000}
JOBS=${JOBS:-2}
SCENARIO=${SCENARIO:-fast-3}
CONFIG=data/study/bias/omega-0.9.toml
sub=omega-0.9
[ "$SCENARIO" = fast-3 ] || sub=$SCENARIO/omega-0.9
work=data/runs/bias/$sub
out=data/study/results/observe/$SCENARIO
cargo build --release --locked
bin=target/release/evasion
mkdir -p "$work" "$out"
start=$(date +%s)
for scenario in "data/study/bias/$SCENARIO-no-bias.toml" "data/study/bias/$SCENARIO-no-bias-observed.toml"; do
  for seed in 1 2 3; do echo "$scenario $seed"; done
done | xargs -P "$JOBS" -L 1 sh -c '
  name=$(basename "$0" .toml); dir='"$work"'/$name-$1
  [ -f "$dir/policy.bin" ] && exit 0
  rm -rf "$dir"
  '"$bin"' train --scenario "$0" --agent pqn --preset tuned --seed "$1" --steps '"$STEPS"' --config '"$CONFIG"' --out "$dir" --quiet > /dev/null'
python3 - "$work" "$SCENARIO" > "$out/table.md" <<'PY'
import csv, statistics, sys
work, base = sys.argv[1], sys.argv[2]
print("| scenario | observation | best validation, seeds 1 / 2 / 3 | mean best | mean of the last 4 validations |")
print("|---|---|---|---|---|")
for name, what in [(f"{base}-no-bias", "relative (no time, no start distances)"),
                   (f"{base}-no-bias-observed", "relative + remaining fraction of T + margin to each start distance")]:
    best, last = [], []
    for seed in (1, 2, 3):
        rates = [float(r["success_rate"]) for r in csv.DictReader(open(f"{work}/{name}-{seed}/validation.csv"))]
        best.append(max(rates))
        last.append(statistics.mean(rates[-4:]))
    print(f"| {base}, d = 0 | {what} | {' / '.join('%.3f' % b for b in best)} | {statistics.mean(best):.3f} | {statistics.mean(last):.3f} |")
PY
{
  echo
  echo "PQN on $SCENARIO with d = 0, tuned preset with omega 0.9 ($CONFIG), $STEPS env steps per run; success on"
  echo "1000 validation episodes (training half) per check, every 2.5M env steps. Produced by data/study/observe.sh"
  echo "in $(( $(date +%s) - start )) s, $JOBS runs at a time on $(nproc) cores, code $(git rev-parse --short HEAD)."
} >> "$out/table.md"
cat "$out/table.md"
