#!/usr/bin/env bash
# A single-node Slurm (Debian's slurm-wlm + munge) for testing cluster runs.
# Everything lives under one directory $R (default /tmp/gearsweep-slurm, or
# SLURM_LOCAL_DIR); `stop` ends exactly the PIDs `start` recorded.
#   scripts/slurm-local.sh start   # prints the SLURM_CONF to export
#   scripts/slurm-local.sh status
#   scripts/slurm-local.sh stop
set -euo pipefail
R=${SLURM_LOCAL_DIR:-/tmp/gearsweep-slurm}
export SLURM_CONF=$R/slurm.conf

die() {
  echo "slurm-local: $*" >&2
  for f in "$R"/log/*.log; do
    [ -f "$f" ] && { echo "--- $f (last lines)" >&2; tail -n 20 "$f" >&2; }
  done
  exit 1
}

start() {
  for b in munged mungekey slurmctld slurmd sinfo sbatch; do
    command -v "$b" >/dev/null || die "$b not found: apt-get install -y slurm-wlm munge"
  done
  if [ -f "$R/slurmctld.pid" ] && kill -0 "$(cat "$R/slurmctld.pid")" 2>/dev/null; then
    echo "already running; export SLURM_CONF=$SLURM_CONF"
    return
  fi
  mkdir -p "$R"/{state,spool,log}
  local host
  host=$(hostname -s)
  local cpus
  cpus=$(nproc)
  cat > "$R/slurm.conf" <<CONF
ClusterName=gearsweep-local
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$R/munge.sock
CredType=cred/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
SchedulerParameters=sched_interval=1
DependencyParameters=kill_invalid_depend
MinJobAge=300
StateSaveLocation=$R/state
SlurmdSpoolDir=$R/spool
SlurmctldPidFile=$R/slurmctld.pid
SlurmdPidFile=$R/slurmd.pid
SlurmctldLogFile=$R/log/slurmctld.log
SlurmdLogFile=$R/log/slurmd.log
SlurmctldPort=16817
SlurmdPort=16818
NodeName=$host CPUs=$cpus RealMemory=2000 State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
  mungekey --create --keyfile="$R/munge.key" --force >/dev/null 2>&1 || die "mungekey failed"
  munged -F --force --key-file="$R/munge.key" --socket="$R/munge.sock" \
    --pid-file="$R/munged.pid" --seed-file="$R/munged.seed" --log-file="$R/log/munged.log" >> "$R/log/munged.out" 2>&1 &
  echo $! > "$R/munged.started"
  for _ in $(seq 50); do [ -S "$R/munge.sock" ] && break; sleep 0.1; done
  [ -S "$R/munge.sock" ] || die "munged did not start"
  slurmctld -D -f "$R/slurm.conf" >> "$R/log/slurmctld.out" 2>&1 &
  echo $! > "$R/slurmctld.started"
  slurmd -D -f "$R/slurm.conf" >> "$R/log/slurmd.out" 2>&1 &
  echo $! > "$R/slurmd.started"
  for _ in $(seq 100); do
    state=$(sinfo -h -o %T 2>/dev/null || true)
    [ "$state" = "idle" ] && { echo "started; export SLURM_CONF=$SLURM_CONF"; return; }
    sleep 0.2
  done
  cat "$R"/log/*.out >&2 || true
  die "the node did not become idle (sinfo says: ${state:-nothing})"
}

stop() {
  for d in slurmd slurmctld munged; do
    if [ -f "$R/$d.started" ]; then
      pid=$(cat "$R/$d.started")
      kill "$pid" 2>/dev/null || true
      for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
      kill -9 "$pid" 2>/dev/null || true
      rm -f "$R/$d.started"
    fi
  done
  echo "stopped"
}

status() {
  for d in munged slurmctld slurmd; do
    if [ -f "$R/$d.started" ] && kill -0 "$(cat "$R/$d.started")" 2>/dev/null; then
      echo "$d running (pid $(cat "$R/$d.started"))"
    else
      echo "$d not running"
    fi
  done
  sinfo 2>/dev/null || true
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  status) status ;;
  *) echo "usage: $0 start|stop|status" >&2; exit 2 ;;
esac
