#!/usr/bin/env bash
# Instructions per simulated step, which repeat exactly where wall-clock medians on a shared VM do
# not (docs/performance.md, "Instructions per step"): each workload under callgrind at two run
# lengths, the difference divided by the steps between them, so the setup cancels.
#
#   benches/instructions.sh        # needs valgrind; about a minute
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked --example step_loop --example batch_loop
ex=target/release/examples
collected() {
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$@" 2>&1 |
    sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
per_step() { # long short steps-between
  python3 -c 'import sys; print("%.1f" % ((int(sys.argv[1]) - int(sys.argv[2])) / float(sys.argv[3])))' "$@"
}
echo "| workload | instructions per step |"
echo "|---|---|"
# 1024 slow-3 games on one thread: 330 and 30 rounds.
echo "| batched core, per env step | $(per_step "$(collected $ex/batch_loop 330)" "$(collected $ex/batch_loop 30)" $((300 * 1024))) |"
for strategy in voronoi pure; do
  echo "| lone \`Env\`, $strategy n = 3, per step | $(per_step "$(collected $ex/step_loop $strategy 3 1100000)" "$(collected $ex/step_loop $strategy 3 100000)" 1000000) |"
done
