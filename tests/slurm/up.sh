#!/usr/bin/env bash
# Starts a throwaway one-node Slurm cluster (munged, slurmctld, slurmd) on this machine from
# Debian's packages, as root and without systemd; writes the daemons' PIDs to $SLURM_CI_DIR/pids.
set -euo pipefail
SLURM_CI_DIR=${SLURM_CI_DIR:?set SLURM_CI_DIR to a scratch folder}
mkdir -p "$SLURM_CI_DIR"

# munge: a key and its runtime folder (no systemd-tmpfiles here, so /run/munge is missing).
[ -s /etc/munge/munge.key ] || mungekey --create --keyfile=/etc/munge/munge.key
chown munge:munge /etc/munge/munge.key
chmod 0400 /etc/munge/munge.key
install -d -o munge -g munge -m 0755 /run/munge
install -d -o munge -g munge -m 0700 /var/log/munge /var/lib/munge
# setpriv execs (runuser and su fork), so $! is munged itself.
setpriv --reuid=munge --regid=munge --init-groups /usr/sbin/munged -F \
  >"$SLURM_CI_DIR/munged.out" 2>&1 &
echo "munged_pid=$!" >"$SLURM_CI_DIR/pids"
for _ in $(seq 1 50); do munge -n >/dev/null 2>&1 && break; sleep 0.1; done
munge -n | unmunge >/dev/null

# slurm.conf with this machine's CPUs and memory, on loopback; a clean state folder every start.
host=$(hostname -s)
node_hw=$(slurmd -C | head -1 | sed 's/^NodeName=[^ ]* //')
rm -rf /var/spool/slurmctld /var/spool/slurmd
install -d -m 0755 /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm
cat >/etc/slurm/slurm.conf <<CONF
ClusterName=ci
SlurmctldHost=${host}(127.0.0.1)
SlurmUser=root
AuthType=auth/munge
CredType=cred/munge
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SwitchType=switch/none
MailProg=/bin/true
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SlurmctldTimeout=30
SlurmdTimeout=30
InactiveLimit=0
KillWait=5
Waittime=0
MinJobAge=300
NodeName=${host} NodeAddr=127.0.0.1 ${node_hw} State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF

# The daemons in the foreground (-D), backgrounded here so that their PIDs are ours.
/usr/sbin/slurmctld -D >"$SLURM_CI_DIR/slurmctld.out" 2>&1 &
echo "slurmctld_pid=$!" >>"$SLURM_CI_DIR/pids"
/usr/sbin/slurmd -D >"$SLURM_CI_DIR/slurmd.out" 2>&1 &
echo "slurmd_pid=$!" >>"$SLURM_CI_DIR/pids"

state=
for _ in $(seq 1 120); do
  state=$(sinfo -h -N -o '%T' 2>/dev/null || true)
  [ "$state" = idle ] && break
  sleep 0.5
done
if [ "$state" != idle ]; then
  echo "slurm node never became idle (state '$state')" >&2
  sinfo -N -l >&2 || true
  tail -30 /var/log/slurm/slurmctld.log /var/log/slurm/slurmd.log >&2 || true
  exit 1
fi
