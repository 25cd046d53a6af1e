#!/usr/bin/env bash
# A throwaway one-node Slurm cluster in one directory, for tests and for trying the job-array
# scripts on a single machine (see docs/batch.md, "Slurm"). Nothing of the machine's own Slurm or
# munge configuration is read or touched: the munge key, socket, slurm.conf, state, spool, pid
# and log files all live under DIR, and the daemons listen on non-default ports.
#
#   local-cluster.sh start DIR    generate the configuration, start munged, slurmctld and slurmd,
#                                 wait until the node is idle (prints: export SLURM_CONF=DIR/slurm.conf)
#   local-cluster.sh stop DIR     stop the three daemons by the pids in their pid files
#   local-cluster.sh logs DIR     print the daemons' logs (for a failed test)
#
# Needs root (munged and slurmd run as root here: SlurmUser=root, no systemd) and Debian's
# slurm-wlm and munge packages (scripts/install-deps.sh). Environment: THERMOCAL_SLURM_PORT (first
# of two ports, default 16817).
set -euo pipefail

usage() { echo "usage: $0 start|stop|logs DIR" >&2; exit 2; }
[ $# -eq 2 ] || usage
action="$1"
dir="$(mkdir -p "$2" && cd "$2" && pwd)"
port="${THERMOCAL_SLURM_PORT:-16817}"

start() {
  if [ "$(id -u)" -ne 0 ]; then echo "local-cluster: needs root" >&2; exit 2; fi
  for exe in munged slurmctld slurmd sinfo; do
    command -v "$exe" >/dev/null 2>&1 || [ -x "/usr/sbin/$exe" ] ||
      { echo "local-cluster: $exe not found (apt-get install slurm-wlm munge)" >&2; exit 2; }
  done
  export PATH="/usr/sbin:$PATH"
  mkdir -p "$dir/munge" "$dir/state" "$dir/spool" "$dir/log" "$dir/run"
  chmod 0700 "$dir/munge"
  # munged refuses keys that others can read and directories others can write.
  head -c 1024 /dev/urandom > "$dir/munge/munge.key"
  chmod 0400 "$dir/munge/munge.key"
  munged -f --key-file="$dir/munge/munge.key" --socket="$dir/munge/sock" \
         --pid-file="$dir/run/munged.pid" --log-file="$dir/log/munged.log" \
         --seed-file="$dir/munge/seed"

  local host cpus mem_mb
  host="$(hostname -s)"
  cpus="$(nproc)"
  # RealMemory a little below the machine's, so the node is never drained for having less.
  mem_mb="$(awk '/MemTotal/ {print int($2 / 1024 * 0.9)}' /proc/meminfo)"
  cat > "$dir/slurm.conf" <<CONF
ClusterName=thermocal-test
SlurmctldHost=$host
AuthType=auth/munge
CryptoType=crypto/munge
AuthInfo=socket=$dir/munge/sock
SlurmUser=root
SlurmdUser=root
SlurmctldPort=$port
SlurmdPort=$((port + 1))
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/run/slurmctld.pid
SlurmdPidFile=$dir/run/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
MpiDefault=none
SchedulerType=sched/builtin
# Test clusters: schedule pending and dependent jobs at once, not on the minute-long default cycle.
SchedulerParameters=sched_interval=1,defer_batch=0
NodeName=$host CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
  export SLURM_CONF="$dir/slurm.conf"
  slurmctld -f "$dir/slurm.conf"
  slurmd -f "$dir/slurm.conf"
  # The node registers within a few seconds; give it 60.
  local state=""
  for _ in $(seq 1 120); do
    state="$(sinfo -h -N -o '%t' 2>/dev/null | head -1 || true)"
    if [ "$state" = "idle" ]; then
      echo "export SLURM_CONF=$dir/slurm.conf"
      return 0
    fi
    sleep 0.5
  done
  echo "local-cluster: the node did not come up (state '${state:-none}'); logs follow" >&2
  logs >&2
  stop
  exit 2
}

stop() {
  local pidfile pid
  for pidfile in "$dir/run/slurmd.pid" "$dir/run/slurmctld.pid" "$dir/run/munged.pid"; do
    [ -s "$pidfile" ] || continue
    pid="$(cat "$pidfile")"
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 1 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null || true
    rm -f "$pidfile"
  done
}

logs() {
  local f
  for f in "$dir"/log/*.log; do
    [ -f "$f" ] || continue
    echo "==> $f <=="
    tail -n 50 "$f"
  done
}

case "$action" in
  start) start ;;
  stop) stop ;;
  logs) logs ;;
  *) usage ;;
esac
