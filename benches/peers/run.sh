#!/usr/bin/env bash
# One command: our criterion benches, then every peer script, then the markdown comparison table.
# Usage: benches/peers/run.sh [--skip-rust] [--skip-peers]
#   BENCH_ARGS   extra criterion arguments, e.g. "--warm-up-time 1 --measurement-time 3"
#   CARGO_TARGET_DIR is honoured; results go to benches/peers/results/ (table.md, peers.txt, logs).
set -uo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
target=${CARGO_TARGET_DIR:-$root/target}
python=$here/.venv/bin/python
out=$here/results
skip_rust=0 skip_peers=0
for arg in "$@"; do
  case $arg in
    --skip-rust) skip_rust=1 ;;
    --skip-peers) skip_peers=1 ;;
    *) echo "unknown argument $arg" >&2; exit 2 ;;
  esac
done
[ -x "$python" ] || { echo "no virtualenv: run benches/peers/setup.sh first" >&2; exit 1; }
mkdir -p "$out"
since=$(date +%s)

if [ $skip_rust = 0 ]; then
  for bench in sim_step dqn_update qtable train_loop; do
    if [ ! -f "$root/benches/$bench.rs" ]; then
      echo "cargo bench $bench: missing" >&2
      continue
    fi
    echo "cargo bench --bench $bench ..." >&2
    # shellcheck disable=SC2086
    (cd "$root" && nice -n 0 cargo bench --bench "$bench" -- ${BENCH_ARGS:-}) \
      >"$out/cargo_$bench.log" 2>&1 || echo "cargo bench $bench failed: see $out/cargo_$bench.log" >&2
  done
else
  since=0
fi

if [ $skip_peers = 0 ]; then
  : >"$out/peers.txt"
  for script in mpe_simple_tag numpy_pointmass numpy_tabular dqn_update_jax dqn_update_torch sb3_dqn_cartpole; do
    echo "peer $script.py ..." >&2
    nice -n 0 "$python" "$here/$script.py" | tee -a "$out/peers.txt" >&2 \
      || echo "peer $script.py failed" >&2
  done
fi

"$python" "$here/report.py" --peers "$out/peers.txt" --criterion "$target/criterion" \
  --root "$root" --since "$since" --logs "$out" | tee "$out/table.md"
