#!/usr/bin/env bash
# Stops exactly the daemons up.sh started, by the PIDs it wrote.
SLURM_CI_DIR=${SLURM_CI_DIR:?set SLURM_CI_DIR to a scratch folder}
[ -f "$SLURM_CI_DIR/pids" ] || exit 0
. "$SLURM_CI_DIR/pids"
for p in "${slurmd_pid:-}" "${slurmctld_pid:-}" "${munged_pid:-}"; do
  [ -n "$p" ] && kill "$p" 2>/dev/null || true
done
for p in "${slurmd_pid:-}" "${slurmctld_pid:-}" "${munged_pid:-}"; do
  [ -n "$p" ] || continue
  for _ in $(seq 1 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
  kill -0 "$p" 2>/dev/null && kill -9 "$p" 2>/dev/null || true
done
rm -f "$SLURM_CI_DIR/pids"
