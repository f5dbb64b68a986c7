#!/usr/bin/env bash
# A one-node Slurm cluster on 127.0.0.1 for tests (Debian's slurm-wlm and munge, from
# scripts/install-deps.sh): munged, slurmctld and slurmd, configured and spooled in DIR, started
# without systemd and stopped by the PIDs they wrote. Runs as root (SlurmUser=root).
#
#   local_cluster.sh start DIR [CPUS]   writes DIR/slurm.conf, starts the daemons, waits until the
#                                       node is idle; prints `export SLURM_CONF=DIR/slurm.conf`
#   local_cluster.sh stop DIR           stops them (by PID) and waits until they are gone
#
# Any daemon that does not come up is a failure with its log on stderr (never a silent skip).
set -euo pipefail

cmd=${1:?usage: local_cluster.sh start|stop DIR [CPUS]}
dir=$(realpath -m "${2:?usage: local_cluster.sh start|stop DIR [CPUS]}")
cpus=${3:-2}

fail() {
  echo "local_cluster.sh: $*" >&2
  for f in munged.log slurmctld.log slurmd.log; do
    [ -f "$dir/$f" ] && { echo "--- $dir/$f (last lines)" >&2; tail -n 25 "$dir/$f" >&2; }
  done
  exit 1
}

stop_pid() {  # stop_pid FILE: TERM the PID in FILE, wait up to 10 s, then KILL it
  local f=$1 pid
  [ -f "$f" ] || return 0
  pid=$(cat "$f" 2>/dev/null || true)
  [ -n "$pid" ] || return 0
  kill -TERM "$pid" 2>/dev/null || { rm -f "$f"; return 0; }
  for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
  kill -0 "$pid" 2>/dev/null && kill -KILL "$pid" 2>/dev/null || true
  rm -f "$f"
}

if [ "$cmd" = stop ]; then
  stop_pid "$dir/slurmd.pid"
  stop_pid "$dir/slurmctld.pid"
  stop_pid "$dir/munged.pid"
  exit 0
fi
[ "$cmd" = start ] || fail "unknown command $cmd (start or stop)"

for b in munged mungekey slurmctld slurmd sinfo; do
  command -v "$b" >/dev/null || PATH=$PATH:/usr/sbin:/sbin
  command -v "$b" >/dev/null || fail "$b is not installed (bash scripts/install-deps.sh installs slurm-wlm and munge)"
done
[ "$(id -u)" = 0 ] || fail "runs as root (slurmd starts jobs as their user); this is uid $(id -u)"

mkdir -p "$dir"/{state,spool,munge,munge-key}
chmod 0755 "$dir" "$dir/munge"  # munged wants its socket's directory reachable by all
chmod 0700 "$dir/munge-key"
# Ports from the directory's name, so that two clusters (two test runs) do not meet.
port=$((20000 + $(printf '%s' "$dir" | cksum | cut -d' ' -f1) % 20000))

# munge: a key of our own and a socket in DIR (AuthInfo tells Slurm where it is; its cred_expire
# is also how long a requeued job waits before it starts again: 5 s instead of 120).
[ -f "$dir/munge-key/munge.key" ] || mungekey --create --keyfile="$dir/munge-key/munge.key" >/dev/null 2>&1 ||
  dd if=/dev/urandom of="$dir/munge-key/munge.key" bs=1024 count=1 status=none
chmod 0600 "$dir/munge-key/munge.key"
munged --force --socket="$dir/munge/munge.socket" --key-file="$dir/munge-key/munge.key" --pid-file="$dir/munged.pid" \
  --log-file="$dir/munged.log" --seed-file="$dir/munge/munged.seed" >"$dir/munged.out" 2>&1 ||
  fail "munged did not start: $(cat "$dir/munged.out")"

cat >"$dir/slurm.conf" <<EOF
ClusterName=elemental-test
SlurmctldHost=localhost
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge/munge.socket,cred_expire=5
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
ReturnToService=2
SlurmdParameters=config_overrides
SchedulerParameters=sched_interval=2,bf_interval=2
MinJobAge=600
KillWait=5
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=4096 State=UNKNOWN
PartitionName=test Nodes=localhost Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
EOF

slurmctld -f "$dir/slurm.conf" -i >"$dir/slurmctld.out" 2>&1 || fail "slurmctld did not start: $(cat "$dir/slurmctld.out")"
slurmd -f "$dir/slurm.conf" -N localhost >"$dir/slurmd.out" 2>&1 || fail "slurmd did not start: $(cat "$dir/slurmd.out")"

export SLURM_CONF="$dir/slurm.conf"
for _ in $(seq 300); do
  state=$(sinfo -h -N -o '%T' 2>/dev/null | head -n1 || true)
  case "$state" in idle*) echo "export SLURM_CONF=$dir/slurm.conf"; exit 0 ;; esac
  sleep 0.1
done
fail "the node did not become idle in 30 s (sinfo says: ${state:-nothing})"
