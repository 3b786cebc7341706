#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, from Debian 12's packages (slurm-wlm 22.05,
# munge): to try `blurmatch batch --engine slurm`, and for its tests. As root.
#
#   scripts/slurm-local.sh start    munged, slurmctld and slurmd on this host; returns when the
#                                   node is idle (installs slurm-wlm and munge when missing)
#   scripts/slurm-local.sh stop     stops the three (only those this script started, by pid file)
#   scripts/slurm-local.sh status   sinfo and the daemons' pids
#
# It writes /etc/slurm/slurm.conf (marked as its own; an existing slurm.conf that is not
# its own is left alone and the script stops), with one partition `batch` holding this
# node, accounting off (no slurmdbd: sacct answers "accounting storage is disabled"),
# finished jobs kept by scontrol for MinJobAge=600 s, and each finished job logged to
# /var/log/slurm/jobcomp.log (jobcomp/filetxt). Logs: /var/log/slurm/, /var/log/munge/.
# Exit codes: 0 done; 77 it cannot run here (not root, or the packages cannot be installed);
# 1 a daemon did not start (the log to read is named).
set -euo pipefail

MARK="# written by blurmatch scripts/slurm-local.sh"
CONF=/etc/slurm/slurm.conf
HOST=$(hostname -s)

say() { echo "slurm-local: $*"; }
cannot() { echo "slurm-local: $*" >&2; exit 77; }
fail() { echo "slurm-local: error: $*" >&2; exit 1; }

pid_alive() { [[ -f "$1" ]] && kill -0 "$(cat "$1")" 2>/dev/null; }

ensure_packages() {
  if command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v munged >/dev/null \
     && command -v sbatch >/dev/null; then return 0; fi
  say "installing slurm-wlm and munge (Debian packages)"
  export DEBIAN_FRONTEND=noninteractive
  if ! apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null 2>&1; then
    apt-get update -qq >/dev/null 2>&1 || true
    apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null 2>&1 \
      || cannot "slurm-wlm and munge are not installed and apt-get could not install them"
  fi
}

munge_works() { munge -n </dev/null 2>/dev/null | unmunge >/dev/null 2>&1; }

start_munge() {
  # A live pid file is not enough (a pid can be reused): munged must answer.
  if pid_alive /run/munge/munged.pid && munge_works; then return 0; fi
  [[ -c /dev/null ]] || fail "/dev/null is not the null device on this machine (ls -l /dev/null): munged cannot start"
  # A fresh machine has no /run/munge; munged runs as the munge user.
  mkdir -p /run/munge /var/log/munge /var/lib/munge /etc/munge
  chown munge:munge /run/munge /var/log/munge /var/lib/munge /etc/munge
  chmod 0755 /run/munge
  chmod 0700 /var/log/munge /var/lib/munge /etc/munge
  if [[ ! -s /etc/munge/munge.key ]]; then
    if command -v mungekey >/dev/null; then mungekey --create --keyfile=/etc/munge/munge.key
    else dd if=/dev/urandom of=/etc/munge/munge.key bs=1 count=1024 status=none; fi
    chown munge:munge /etc/munge/munge.key
    chmod 0400 /etc/munge/munge.key
  fi
  # The daemons must not inherit the script's lock (fd 9): a daemon holding it
  # would block every later start and stop.
  su -s /bin/sh munge -c /usr/sbin/munged 9>&- || fail "munged did not start (/var/log/munge/munged.log)"
  for _ in $(seq 50); do munge_works && return 0; sleep 0.1; done
  fail "munge -n | unmunge does not succeed (/var/log/munge/munged.log)"
}

write_conf() {
  if [[ -f "$CONF" ]] && ! grep -qF "$MARK" "$CONF"; then
    fail "$CONF exists and is not this script's: this machine has its own Slurm; use it (docs/batch.md)"
  fi
  mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm
  # The node as slurmd sees it (CPUs, sockets, memory), so it is not drained for a mismatch.
  local node
  node=$(slurmd -C | head -1)
  cat > "$CONF.tmp" <<CONF
$MARK
ClusterName=blurmatch-local
SlurmctldHost=$HOST
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=/var/log/slurm/jobcomp.log
MinJobAge=600
MaxArraySize=100001
ReturnToService=2
SlurmctldTimeout=30
SlurmdTimeout=60
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
$node State=UNKNOWN
PartitionName=batch Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
CONF
  mv "$CONF.tmp" "$CONF"
}

wait_idle() {
  # 30 s of wall time whatever each sinfo takes (one that cannot reach
  # slurmctld waits out its own timeout).
  local state="" deadline=$((SECONDS + 30))
  while ((SECONDS < deadline)); do
    state=$(sinfo -h -n "$HOST" -o %T 2>/dev/null | head -1 || true)
    case "$state" in
      idle|mixed|allocated) say "node $HOST $state (partition batch)"; return 0 ;;
      down*|drain*|drained*) scontrol update nodename="$HOST" state=resume >/dev/null 2>&1 || true ;;
    esac
    sleep 0.2
  done
  fail "node $HOST is '${state:-unknown}' after 30 s (/var/log/slurm/slurmctld.log, slurmd.log)"
}

start() {
  [[ $(id -u) -eq 0 ]] || cannot "needs root (munged, slurmctld and slurmd run as root on one node)"
  ensure_packages
  start_munge
  write_conf
  if ! pid_alive /run/slurmctld.pid; then
    slurmctld 9>&- || fail "slurmctld did not start (/var/log/slurm/slurmctld.log)"
  fi
  if ! pid_alive /run/slurmd.pid; then
    slurmd 9>&- || fail "slurmd did not start (/var/log/slurm/slurmd.log)"
  fi
  wait_idle
}

stop_pid() {
  local file=$1 name=$2
  if pid_alive "$file"; then
    local pid
    pid=$(cat "$file")
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || { say "$name stopped"; return 0; }; sleep 0.1; done
    say "$name (pid $pid) still running after 5 s"
  fi
}

stop() {
  [[ $(id -u) -eq 0 ]] || cannot "needs root"
  stop_pid /run/slurmd.pid slurmd
  stop_pid /run/slurmctld.pid slurmctld
  stop_pid /run/munge/munged.pid munged
}

status() {
  for f in /run/munge/munged.pid /run/slurmctld.pid /run/slurmd.pid; do
    if pid_alive "$f"; then echo "$(basename "$f" .pid): running (pid $(cat "$f"))"; else echo "$(basename "$f" .pid): not running"; fi
  done
  sinfo 2>/dev/null || true
}

# One start or stop at a time (tests in parallel processes each start the cluster).
lock() { exec 9>/run/blurmatch-slurm-local.lock && flock 9; }

case "${1:-}" in
  start) [[ $(id -u) -eq 0 ]] && lock; start ;;
  stop) [[ $(id -u) -eq 0 ]] && lock; stop ;;
  status) status ;;
  *) echo "usage: scripts/slurm-local.sh start|stop|status" >&2; exit 2 ;;
esac
