#!/usr/bin/env bash
# A single-node Slurm cluster on localhost for the sweep's Slurm test: its own munge key and socket,
# slurmctld and slurmd with a configuration, state and logs in DIR, on two free ports.
#   slurm_local.sh start DIR   prints SLURM_CONF=DIR/slurm.conf once the node is idle
#   slurm_local.sh stop DIR    stops the three daemons
# Exits 77 (skip) with the reason on stderr where such a cluster cannot start here.
set -euo pipefail
cmd=$1
D=$(realpath -m "$2")
stop() {
  for p in slurmd slurmctld munged; do
    [ -f "$D/$p.pid" ] && kill "$(cat "$D/$p.pid")" 2>/dev/null || true
  done
  for _ in $(seq 50); do
    alive=0
    for p in slurmd slurmctld munged; do
      [ -f "$D/$p.pid" ] && kill -0 "$(cat "$D/$p.pid")" 2>/dev/null && alive=1
    done
    [ $alive = 0 ] && return 0
    sleep 0.1
  done
}
if [ "$cmd" = stop ]; then stop; exit 0; fi
skip() { echo "slurm_local.sh: $*" >&2; exit 77; }
for b in munged slurmctld slurmd sbatch squeue sinfo; do
  command -v "$b" >/dev/null || [ -x "/usr/sbin/$b" ] || skip "$b is not installed (Debian: slurm-wlm, munge)"
done
[ "$(id -u)" = 0 ] || skip "slurmd launches jobs as their user and must run as root here (uid $(id -u))"
export PATH=/usr/sbin:$PATH
mkdir -p "$D"/{state,spool,log}
head -c 1024 /dev/urandom > "$D/munge.key"
chmod 600 "$D/munge.key"
munged --key-file="$D/munge.key" --socket="$D/munge.socket" --pid-file="$D/munged.pid" \
  --log-file="$D/log/munged.log" --seed-file="$D/munge.seed" --force >/dev/null 2>&1 ||
  skip "munged did not start (see $D/log/munged.log)"
free_port() { /usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
P1=$(free_port); P2=$(free_port)
while [ "$P2" = "$P1" ]; do P2=$(free_port); done
H=$(hostname -s)
cat > "$D/slurm.conf" <<C
ClusterName=rcfdtest
SlurmctldHost=$H(127.0.0.1)
SlurmctldPort=$P1
SlurmdPort=$P2
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$D/munge.socket
CredType=cred/munge
StateSaveLocation=$D/state
SlurmdSpoolDir=$D/spool
SlurmctldPidFile=$D/slurmctld.pid
SlurmdPidFile=$D/slurmd.pid
SlurmctldLogFile=$D/log/slurmctld.log
SlurmdLogFile=$D/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
NodeName=$H NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=rcfdtest Nodes=ALL Default=YES MaxTime=INFINITE State=UP
C
export SLURM_CONF=$D/slurm.conf
slurmctld -f "$D/slurm.conf" || { stop; skip "slurmctld did not start (see $D/log/slurmctld.log)"; }
slurmd -f "$D/slurm.conf" || { stop; skip "slurmd did not start (see $D/log/slurmd.log)"; }
for _ in $(seq 100); do
  if sinfo -h -o %t 2>/dev/null | grep -q idle; then echo "SLURM_CONF=$D/slurm.conf"; exit 0; fi
  sleep 0.2
done
stop
skip "the node did not come up idle in 20 s: $(tail -n 3 "$D/log/slurmd.log" 2>/dev/null)"
