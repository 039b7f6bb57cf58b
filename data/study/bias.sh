#!/usr/bin/env bash
# The fast bias (docs/study.md, "The fast bias"): PQN (tuned preset, omega OMEGA, the snapshot
# chosen on 1000 validation episodes every 2.5M env steps) on SCENARIO (fast-3) with the paper's bias, with
# `reward.escape_keeps_bias`, and with no bias, on training seeds 1-3; measured on validation
# episodes of the training half only.
#
#   data/study/bias.sh               # omega 0.99: 9 runs of 30M env steps, JOBS at a time (default 2)
#   OMEGA=0.9 data/study/bias.sh     # the tuned fast preset's horizon
#   SCENARIO=fast-4 OMEGA=0.9 data/study/bias.sh
#
# Runs go to data/runs/bias/omega-OMEGA/ (git-ignored); the table to
# data/study/results/bias/omega-OMEGA/table.md (fast-3) or .../SCENARIO/omega-OMEGA/table.md.
set -euo pipefail
cd "$(dirname "$0")/../.."
STEPS=${STEPS:-30000000}
JOBS=${JOBS:-2}
OMEGA=${OMEGA:-0.99}
SCENARIO=${SCENARIO:-fast-3}
CONFIG=data/study/bias/omega-$OMEGA.toml
sub=omega-$OMEGA
[ "$SCENARIO" = fast-3 ] || sub=$SCENARIO/omega-$OMEGA
work=data/runs/bias/$sub
out=data/study/results/bias/$sub
cargo build --release --locked
bin=target/release/evasion
mkdir -p "$work" "$out"
start=$(date +%s)
for scenario in "$SCENARIO" "data/study/bias/$SCENARIO-keeps-bias.toml" "data/study/bias/$SCENARIO-no-bias.toml"; do
  for seed in 1 2 3; do echo "$scenario $seed"; done
done | xargs -P "$JOBS" -L 1 sh -c '
  name=$(basename "$0" .toml); dir='"$work"'/$name-$1
  [ -f "$dir/policy.bin" ] && exit 0
  rm -rf "$dir"
  '"$bin"' train --scenario "$0" --agent pqn --preset tuned --seed "$1" --steps '"$STEPS"' --config '"$CONFIG"' --out "$dir" --quiet > /dev/null'
python3 - "$work" "$SCENARIO" > "$out/table.md" <<'PY'
import csv, statistics, sys
work, base = sys.argv[1], sys.argv[2]
print("| scenario | reward | best validation, seeds 1 / 2 / 3 | mean best | mean of the last 4 validations |")
print("|---|---|---|---|---|")
for name, what in [(base, "paper: d = 1.5/n every step"),
                   (f"{base}-keeps-bias", "an escape keeps the bias of the steps it leaves"),
                   (f"{base}-no-bias", "d = 0")]:
    best, last = [], []
    for seed in (1, 2, 3):
        rows = list(csv.DictReader(open(f"{work}/{name}-{seed}/validation.csv")))
        rates = [float(r["success_rate"]) for r in rows]
        best.append(max(rates))
        last.append(statistics.mean(rates[-4:]))
    print(f"| {name} | {what} | {' / '.join('%.3f' % b for b in best)} | {statistics.mean(best):.3f} | {statistics.mean(last):.3f} |")
PY
{
  echo
  echo "PQN on $SCENARIO, tuned preset with omega $OMEGA ($CONFIG), $STEPS env steps per run; success on 1000"
  echo "validation episodes (training half) per check, every 2.5M env steps. Produced by data/study/bias.sh"
  echo "in $(( $(date +%s) - start )) s, $JOBS runs at a time on $(nproc) cores, code $(git rev-parse --short HEAD)."
} >> "$out/table.md"
cat "$out/table.md"
