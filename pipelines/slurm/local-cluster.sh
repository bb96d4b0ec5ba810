#!/usr/bin/env bash
# A real one-node Slurm cluster on this machine, from the distribution's
# packages (Debian: slurm-wlm, munge), for the tests and for trying
# pipelines/slurm/sweep.sh without a cluster. Runs as root, without systemd.
#
#   pipelines/slurm/local-cluster.sh start     write the config, start munged, slurmctld, slurmd;
#                                              wait until the node is idle (idempotent)
#   pipelines/slurm/local-cluster.sh stop      cancel its jobs, stop the daemons: nothing left running
#   pipelines/slurm/local-cluster.sh status    daemons, node state, queue
#   pipelines/slurm/local-cluster.sh env       the line to point Slurm's commands at it:
#                                              eval "$(pipelines/slurm/local-cluster.sh env)"
#
# Everything lives in STOKES_SLURM_DIR (default /tmp/stokes-slurm): slurm.conf,
# its own munge key and socket, state, spool, logs and pid files. The system's
# /etc/slurm and /etc/munge are not touched, so the commands need
# SLURM_CONF=$STOKES_SLURM_DIR/slurm.conf (the `env` line).
#
# The node is this host with its real CPU count (nproc) and memory
# (/proc/meminfo); CPUS=N declares fewer CPUs (e.g. for a scaling figure).
# SLURM_PORT (default 6817) is slurmctld's port, slurmd uses the next one.
set -euo pipefail

dir=${STOKES_SLURM_DIR:-/tmp/stokes-slurm}
conf=$dir/slurm.conf
port=${SLURM_PORT:-6817}
node=$(hostname -s)

say() { echo "local-cluster: $*"; }
die() { echo "local-cluster: $*" >&2; exit 1; }

# A daemon of ours is running if its pid file names a live process of that
# name (a pid file left by a machine's restart may name another process now).
running() {
    local pid
    pid=$(cat "$dir/run/$1.pid" 2>/dev/null) && [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null &&
        [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = "$1" ]
}

node_state() { SLURM_CONF=$conf sinfo -h -n "$node" -o %T 2>/dev/null | head -n1; }

write_config() {
    local cpus mem_mb
    cpus=${CPUS:-$(nproc)}
    mem_mb=$(awk '/^MemTotal:/ { print int($2 / 1024) }' /proc/meminfo)
    mkdir -p "$dir"/{run,log,state,spool,munge}
    chmod 700 "$dir/munge"
    cat > "$conf.tmp" <<CONF
# Written by pipelines/slurm/local-cluster.sh: a one-node cluster on $node.
ClusterName=stokes-local
SlurmctldHost=$node
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
# cred_expire: how long a requeued job waits before it may start again (default 120 s).
AuthInfo=socket=$dir/munge/munge.socket,cred_expire=10
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/run/slurmctld.pid
SlurmdPidFile=$dir/run/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
# No systemd and no cgroup delegation here: track processes by parentage.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
# Schedule within a second or two of a submission, a job end or a requeue.
SchedulerParameters=sched_interval=2,sched_min_interval=100000,bf_interval=2
MinJobAge=600
NodeName=$node CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=debug Nodes=$node Default=YES MaxTime=INFINITE State=UP
CONF
    if ! cmp -s "$conf.tmp" "$conf"; then mv "$conf.tmp" "$conf"; else rm -f "$conf.tmp"; fi
    if [ ! -s "$dir/munge/munge.key" ]; then
        dd if=/dev/urandom bs=1 count=1024 of="$dir/munge/munge.key" status=none
        chmod 400 "$dir/munge/munge.key"
    fi
}

start() {
    [ "$(id -u)" = 0 ] || die "start needs root (it runs munged, slurmctld and slurmd as root)"
    for cmd in munged slurmctld slurmd sinfo; do
        command -v "$cmd" >/dev/null || die "$cmd not found: install Slurm and munge (Debian: apt-get install slurm-wlm munge)"
    done
    if running slurmctld && ! grep -q " CPUs=${CPUS:-$(nproc)} " "$conf"; then
        say "the running node has another CPU count than ${CPUS:-$(nproc)}: restarting"
        stop
    fi
    write_config
    if ! running munged; then
        # --force: munged refuses a socket under /tmp and a log dir owned by root otherwise.
        munged --force --socket="$dir/munge/munge.socket" --key-file="$dir/munge/munge.key" \
            --pid-file="$dir/run/munged.pid" --log-file="$dir/log/munged.log" \
            --seed-file="$dir/munge/munged.seed" 2>>"$dir/log/munged.stderr"
    fi
    # -c: no jobs from an earlier run (stop cancels them all anyway).
    running slurmctld || slurmctld -c -f "$conf"
    running slurmd || slurmd -f "$conf"
    local i state
    for i in $(seq 1 60); do
        state=$(node_state)
        case $state in
            idle|mixed|allocated) say "node $node $state ($(grep -o 'CPUs=[0-9]*' "$conf"), state in $dir)"; return 0 ;;
        esac
        sleep 1
    done
    die "node $node is '${state:-not known}' after 60 s; logs: $dir/log/"
}

stop() {
    if running slurmctld; then
        local jobs
        jobs=$(SLURM_CONF=$conf squeue -h -o %i 2>/dev/null | tr '\n' ' ')
        # shellcheck disable=SC2086
        [ -z "$jobs" ] || SLURM_CONF=$conf scancel --quiet $jobs 2>/dev/null || true
        local i
        for i in $(seq 1 30); do
            [ -z "$(SLURM_CONF=$conf squeue -h -o %i 2>/dev/null)" ] && break
            sleep 1
        done
    fi
    local d pid
    for d in slurmd slurmctld munged; do
        if running "$d"; then
            pid=$(cat "$dir/run/$d.pid")
            kill "$pid"
            for i in $(seq 1 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.2; done
            kill -0 "$pid" 2>/dev/null && kill -9 "$pid"
        fi
        rm -f "$dir/run/$d.pid"
    done
    say "stopped"
}

status() {
    local d rc=0
    for d in munged slurmctld slurmd; do
        if running "$d"; then echo "$d: running (pid $(cat "$dir/run/$d.pid"))"; else echo "$d: stopped"; rc=3; fi
    done
    if [ $rc = 0 ]; then
        SLURM_CONF=$conf sinfo -N -o "%N %T %c %m"
        SLURM_CONF=$conf squeue
    fi
    return $rc
}

case ${1:-} in
    start) start ;;
    stop) stop ;;
    status) status ;;
    env) echo "export SLURM_CONF=$conf" ;;
    *) echo "usage: $0 start|stop|status|env" >&2; exit 2 ;;
esac
