#!/usr/bin/env bash
# Trains PQN cells (tuned preset, one config, training seeds 1-3) and tabulates their validation
# success: the shared body of data/study/bias.sh and data/study/observe.sh, which name the cells.
#
#   data/study/pqn_cells.sh CONFIG WORK OUT COLUMN WHAT CELL...
#
# CELL is `SCENARIO|ROW|LABEL` (a scenario name or file, the table row's first cell, the COLUMN
# cell); a cell's run folders are WORK/<scenario file's stem>-<seed>, kept and reused. WHAT opens
# the table's footer. STEPS (30M) and JOBS (2) from the environment.
set -euo pipefail
cd "$(dirname "$0")/../.."
config=$1 work=$2 out=$3 column=$4 what=$5
shift 5
STEPS=${STEPS:-30000000}
JOBS=${JOBS:-2}
cargo build --release --locked
bin=target/release/evasion
mkdir -p "$work" "$out"
start=$(date +%s)
for cell in "$@"; do
  for seed in 1 2 3; do echo "${cell%%|*} $seed"; done
done | xargs -P "$JOBS" -L 1 sh -c '
  name=$(basename "$0" .toml); dir='"$work"'/$name-$1
  [ -f "$dir/policy.bin" ] && exit 0
  rm -rf "$dir"
  '"$bin"' train --scenario "$0" --agent pqn --preset tuned --seed "$1" --steps '"$STEPS"' --config '"$config"' --out "$dir" --quiet > /dev/null'
python3 - "$work" "$column" "$@" > "$out/table.md" <<'PY'
import csv, os, statistics, sys
work, column, cells = sys.argv[1], sys.argv[2], sys.argv[3:]
print(f"| scenario | {column} | best validation, seeds 1 / 2 / 3 | mean best | mean of the last 4 validations |")
print("|---|---|---|---|---|")
for cell in cells:
    scenario, row, label = cell.split("|")
    name = os.path.basename(scenario).removesuffix(".toml")
    best, last = [], []
    for seed in (1, 2, 3):
        rates = [float(r["success_rate"]) for r in csv.DictReader(open(f"{work}/{name}-{seed}/validation.csv"))]
        best.append(max(rates))
        last.append(statistics.mean(rates[-4:]))
    print(f"| {row} | {label} | {' / '.join('%.3f' % b for b in best)} | {statistics.mean(best):.3f} | {statistics.mean(last):.3f} |")
PY
{
  echo
  echo "$what, $STEPS env steps per run; success on 1000 validation episodes (training half)"
  echo "per check, every 2.5M env steps. Produced in $(( $(date +%s) - start )) s, $JOBS runs at a time on"
  echo "$(nproc) cores, code $(git rev-parse --short HEAD)."
} >> "$out/table.md"
cat "$out/table.md"
