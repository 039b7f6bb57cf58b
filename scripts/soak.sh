#!/usr/bin/env bash
# Soak check: memory stays flat over long runs (README, "Reliability").
#
#   scripts/soak.sh [DASHBOARD_SECONDS] [TRAIN_STEPS]     (defaults: 600 s and 20,000,000 steps)
#   EVASION_BIN=target/debug/evasion scripts/soak.sh 90 1000000
#
# Runs the live dashboard (both learners training) in a private tmux server for DASHBOARD_SECONDS,
# then `evasion train` (DQN, slow-3) for TRAIN_STEPS env steps, sampling each process's resident
# set size (VmRSS) every 5 s. Prints RSS at the first sample, the last, the maximum, and the growth
# from the first sample to the last against the cap stated below:
#   - dashboard: 16 MiB (its curves are decimated to 400 points, the replay list holds 200 lines,
#     the arena one recorded episode);
#   - train: 32 MiB after the replay buffer is full (100,000 transitions; it fills in the first
#     100k env steps, so the first sample is taken at 30 s, well after that).
# Exit code 1 if a growth exceeds its cap. Needs tmux for the dashboard part (skipped without it).
set -euo pipefail
cd "$(dirname "$0")/.."

DASH_S=${1:-600}
STEPS=${2:-20000000}
DASH_CAP_KB=$((16 * 1024))
TRAIN_CAP_KB=$((32 * 1024))
EVERY=5

# EVASION_BIN runs another build instead (say target/debug/evasion, where a release build is not at hand).
if [ -n "${EVASION_BIN:-}" ]; then
  BIN=$(realpath "$EVASION_BIN")
else
  cargo build --release --quiet
  BIN=$PWD/target/release/evasion
fi
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT

rss_kb() { awk '/^VmRSS:/ {print $2}' "/proc/$1/status" 2>/dev/null || true; }

# Samples PID's RSS every $EVERY s (the first after $2 s) while it lives; prints "first last max".
sample() {
  local pid=$1 first_after=$2 until_s=$3 t=0 first="" last="" max=0 r
  sleep "$first_after"; t=$first_after
  while kill -0 "$pid" 2>/dev/null && [ "$t" -le "$until_s" ]; do
    r=$(rss_kb "$pid")
    if [ -n "$r" ]; then
      [ -z "$first" ] && first=$r
      last=$r
      [ "$r" -gt "$max" ] && max=$r
    fi
    sleep "$EVERY"; t=$((t + EVERY))
  done
  echo "$first $last $max"
}

report() {
  local name=$1 first=$2 last=$3 max=$4 cap=$5
  local growth=$((last - first))
  printf '%s: RSS first %d KiB, last %d KiB, max %d KiB, growth %d KiB (cap %d KiB)\n' \
    "$name" "$first" "$last" "$max" "$growth" "$cap"
  [ "$growth" -le "$cap" ]
}

status=0

if command -v tmux >/dev/null 2>&1; then
  SOCK="evasion-soak-$$"
  tmux -L "$SOCK" -f /dev/null new-session -d -s soak -x 120 -y 40 -c "$WORK" \
    "sh -c 'echo \$\$ > $WORK/dash.pid; exec $BIN'"
  for _ in $(seq 1 100); do [ -s "$WORK/dash.pid" ] && break; sleep 0.1; done
  DPID=$(cat "$WORK/dash.pid")
  echo "dashboard: PID $DPID, sampling for $DASH_S s"
  read -r f l m < <(sample "$DPID" 10 "$DASH_S")
  tmux -L "$SOCK" send-keys -t soak q
  sleep 2
  tmux -L "$SOCK" kill-server 2>/dev/null || true
  report "dashboard ($DASH_S s)" "$f" "$l" "$m" "$DASH_CAP_KB" || status=1
else
  echo "dashboard: skipped (tmux is not installed)"
fi

"$BIN" train --scenario slow-3 --agent dqn --preset paper --seed 0 --steps "$STEPS" \
  --out "$WORK/run" --quiet 2>"$WORK/train.log" &
TPID=$!
echo "train: PID $TPID, $STEPS env steps"
start=$(date +%s)
read -r f l m < <(sample "$TPID" 30 1000000)
wait "$TPID"
end=$(date +%s)
report "train ($STEPS env steps, $((end - start)) s)" "$f" "$l" "$m" "$TRAIN_CAP_KB" || status=1
exit $status
