#!/usr/bin/env bash
# The sharded compare against a real Slurm: starts a one-node cluster (up.sh), submits a small
# grid with `compare --slurm 4 --submit`, waits for the merge job, checks that every array task
# COMPLETED and that the merged results equal a local compare of the same grid, then stops the
# daemons it started (down.sh), by PID.
#
#   tests/slurm/run.sh EVASION_BINARY SCRATCH_DIR
#
# Exit 77: Slurm is not there (not root, or Debian's slurmctld, slurmd, slurm-client, munge are not
# installed; .ci/run installs them); the caller decides whether that is a failure.
set -euo pipefail
exe=${1:?usage: run.sh EVASION_BINARY SCRATCH_DIR}
scratch=${2:?usage: run.sh EVASION_BINARY SCRATCH_DIR}
here=$(cd "$(dirname "$0")" && pwd)
ms() { echo $(( $(date +%s%N) / 1000000 )); }

missing=
for tool in slurmctld slurmd sbatch squeue scontrol sinfo munged mungekey setpriv; do
  command -v "$tool" >/dev/null 2>&1 || missing="$missing $tool"
done
if [ -n "$missing" ]; then
  echo "slurm test skipped: missing$missing (apt-get install slurmctld slurmd slurm-client munge)"
  exit 77
fi
if [ "$(id -u)" != 0 ]; then
  echo "slurm test skipped: starting slurmctld, slurmd and munged needs root"
  exit 77
fi
if pgrep -x slurmctld >/dev/null || pgrep -x slurmd >/dev/null; then
  echo "slurm test: a slurmctld or slurmd not started by this test is running; refusing to replace it" >&2
  exit 1
fi

mkdir -p "$scratch"
scratch=$(cd "$scratch" && pwd)
export SLURM_CI_DIR="$scratch/daemons"
trap 'SLURM_CI_DIR="$SLURM_CI_DIR" "$here/down.sh"' EXIT
t0=$(ms)
"$here/up.sh"
t_up=$(ms)
echo "slurm-up: node idle after $((t_up - t0)) ms"

cd "$scratch"
grid=(--scenarios slow-3 fast-3 --agents qtable dqn --seeds 2 --steps 3000
      --eval-episodes 10 --checkpoint-every 1000)
submitted=$("$exe" compare "${grid[@]}" --out sweep --jobs 1 --slurm 4 --submit)
echo "$submitted"
array=$(sed -n 's/^submitted sweep array job \([0-9]*\) .*/\1/p' <<<"$submitted")
merge=$(sed -n 's/.* merge job \([0-9]*\) .*/\1/p' <<<"$submitted")
[ -n "$array" ] && [ -n "$merge" ] || { echo "no job ids in: $submitted" >&2; exit 1; }
grep -q '^#SBATCH --array=0-3%4$' sweep/slurm/sweep.sbatch

for _ in $(seq 1 600); do            # up to 5 minutes
  [ -z "$(squeue -h -j "$array,$merge" 2>/dev/null)" ] && break
  sleep 0.5
done
t_done=$(ms)
echo "slurm-sweep: array and merge left the queue $((t_done - t_up)) ms after the submission began"

states=$(scontrol -o show job "$array" | sed -n 's/.*ArrayTaskId=\([0-9]*\) .*JobState=\([A-Z_]*\) .*/\1 \2/p' | sort -n)
echo "$states"
if [ "$(grep -c ' COMPLETED$' <<<"$states")" != 4 ] || [ "$(wc -l <<<"$states")" != 4 ]; then
  echo "not every array task COMPLETED:" >&2
  scontrol -o show job "$array" >&2 || true
  tail -n 20 sweep/slurm/logs/* >&2 || true
  exit 1
fi
for i in 0 1 2 3; do
  grep -q "shard $i/4: " "sweep/slurm/logs/sweep-${array}_$i.out" \
    || { echo "no shard $i/4 line in its log" >&2; cat "sweep/slurm/logs/sweep-${array}_$i.out" >&2; exit 1; }
done
echo "slurm-sweep: 4/4 array tasks COMPLETED"
merge_state=$(scontrol -o show job "$merge" | sed -n 's/.*JobState=\([A-Z_]*\) .*/\1/p')
if [ "$merge_state" != COMPLETED ] || [ ! -f sweep/report.md ]; then
  echo "merge job $merge ended $merge_state:" >&2
  cat sweep/slurm/logs/merge-* >&2 || true
  exit 1
fi
echo "slurm-merge: job $merge COMPLETED, wrote sweep/report.md"

"$exe" compare "${grid[@]}" --out local --jobs 2 --quiet >/dev/null 2>local.err
t_local=$(ms)
echo "local compare: $((t_local - t_done)) ms"
# results.csv without its two wall-time columns, found by name.
no_wall() {
  awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) drop[i] = ($i == "train_wall_s" || $i == "wall_s_to_threshold") }
           { line = ""; for (i = 1; i <= NF; i++) if (!drop[i]) line = line (line == "" ? "" : ",") $i; print line }' "$1"
}
if ! diff <(no_wall sweep/results.csv) <(no_wall local/results.csv); then
  echo "merged results.csv differs from the local compare's" >&2
  exit 1
fi
rows=$(($(wc -l <sweep/results.csv) - 1))
[ "$rows" = 8 ] || { echo "results.csv has $rows rows, expected 8" >&2; exit 1; }
diff -r sweep/plots local/plots
echo "slurm-merge: results.csv ($rows runs, wall-time columns aside) and plots/ equal the local compare's"
echo "slurm test: total $(( $(ms) - t0 )) ms"
