#!/usr/bin/env bash
# Trains cells of one learner (AGENT, default pqn; tuned preset, one config, training seeds SEEDS)
# and tabulates their validation success: the shared body of data/study/bias.sh,
# data/study/observe.sh and data/study/qtable-budget.sh, which name the cells.
#
#   data/study/learner_cells.sh CONFIG WORK OUT COLUMN WHAT CELL...
#
# CELL is `SCENARIO|ROW|LABEL[|CELL_CONFIG[|FROM[|GUIDE]]]` (a scenario name or file, the table
# row's first cell, the COLUMN cell, a config of the cell's own in place of CONFIG, whose selection
# it keeps, or `-` for CONFIG; FROM, a run-folder prefix whose FROM-<seed>/policy.bin each seed's
# network starts from: `evasion train --init`, a warm start or a curriculum step, or `-`; and GUIDE,
# a DQN policy file the learner is held towards, `evasion train --guide`); a cell's run folders
# are WORK/<scenario file's stem>[--<cell config's stem>][--from-<FROM's stem>][--guided-by-<GUIDE's
# stem>]-<seed>, kept and reused. WHAT opens the table's footer. STEPS (30M), JOBS (2), AGENT and
# SEEDS (the training seeds, "1 2 3") from the environment.
set -euo pipefail
cd "$(dirname "$0")/../.."
config=$1 work=$2 out=$3 column=$4 what=$5
shift 5
STEPS=${STEPS:-30000000}
JOBS=${JOBS:-2}
AGENT=${AGENT:-pqn}
SEEDS=${SEEDS:-"1 2 3"}
export SEEDS
cargo build --release --locked
bin=target/release/evasion
mkdir -p "$work" "$out"
start=$(date +%s)
stamp=$(mktemp)  # run folders whose log.txt is newer were trained by this invocation
trap 'rm -f "$stamp"' EXIT
for cell in "$@"; do
  IFS='|' read -r scenario _ _ cell_config from guide <<<"$cell"
  [ "${cell_config:--}" = - ] && cell_config=$config
  for seed in $SEEDS; do echo "$scenario $seed $cell_config ${from:--} ${guide:--}"; done
done | xargs -P "$JOBS" -L 1 sh -c '
  name=$(basename "$0" .toml)
  [ "$2" = '"$config"' ] || name="$name--$(basename "$2" .toml)"
  init=
  if [ "$3" != - ]; then
    name="$name--from-$(basename "$3")"
    init="--init $3-$1/policy.bin"
  fi
  if [ "$4" != - ]; then
    name="$name--guided-by-$(basename "$4" .bin)"
    init="$init --guide $4"
  fi
  dir='"$work"'/$name-$1
  [ -f "$dir/policy.bin" ] && exit 0
  rm -rf "$dir"
  '"$bin"' train --scenario "$0" --agent '"$AGENT"' --preset tuned --seed "$1" --steps '"$STEPS"' --config "$2" $init --out "$dir" --quiet > /dev/null'
python3 - "$work" "$column" "$@" > "$out/table.md" <<'PY'
import csv, os, statistics, sys
work, column, cells = sys.argv[1], sys.argv[2], sys.argv[3:]
seeds = os.environ["SEEDS"].split()
stem = lambda path: os.path.basename(path).removesuffix(".toml")
print(f"| scenario | {column} | best validation, seed{'s' if len(seeds) > 1 else ''} {' / '.join(seeds)} | mean best | mean of the last 4 validations |")
print("|---|---|---|---|---|")
for cell in cells:
    scenario, row, label, *rest = cell.split("|")
    cell_config = rest[0] if rest and rest[0] != "-" else None
    name = stem(scenario) + (f"--{stem(cell_config)}" if cell_config else "")
    name += "".join(f"--from-{os.path.basename(f)}" for f in rest[1:2] if f != "-")
    name += "".join(f"--guided-by-{stem(g).removesuffix('.bin')}" for g in rest[2:3] if g != "-")
    best, last = [], []
    for seed in seeds:
        rates = [float(r["success_rate"]) for r in csv.DictReader(open(f"{work}/{name}-{seed}/validation.csv"))]
        best.append(max(rates))
        last.append(statistics.mean(rates[-4:]))
    print(f"| {row} | {label} | {' / '.join('%.3f' % b for b in best)} | {statistics.mean(best):.3f} | {statistics.mean(last):.3f} |")
PY
{
  echo
  # The selection the cells' runs used (a cell config keeps its own), as the footer names it.
  selection=$(python3 -c 'import sys, tomllib
config, cells = sys.argv[1], sys.argv[2:]
fields = [c.split("|") for c in cells]
configs = [f[3] if len(f) > 3 and f[3] != "-" else config for f in fields]
picks = [tomllib.load(open(path, "rb")).get("selection") for path in configs]
if None in picks:
    sys.exit("learner_cells.sh: a cell config without [selection] (the footer would not know its checks)")
episodes = sorted({s["episodes"] for s in picks})
every = sorted({s["every"] for s in picks})
print("%s validation episodes (training half) per check, every %s env steps%s" % (
    " or ".join(str(e) for e in episodes), " or ".join("%gM" % (e / 1e6) for e in every),
    ", as each cell'"'"'s config sets" if len(every) > 1 or len(episodes) > 1 else ""))' "$config" "$@")
  echo "$what, $STEPS env steps per run; success on ${selection% per check*}"
  trained=$(find "$work" -name log.txt -newer "$stamp" | wc -l)
  echo "per check${selection#*per check}. Produced in $(( $(date +%s) - start )) s ($trained runs trained, any others kept from earlier), $([ "$JOBS" = 1 ] && echo "one run" || echo "$JOBS runs") at a time on"
  echo "$(nproc) cores, code $(git rev-parse --short HEAD)."
} >> "$out/table.md"
cat "$out/table.md"
