#!/bin/bash
# A real single-node Slurm cluster for the test of the Slurm recipe (tests/cluster.rs;
# docs/cluster.md): munged, slurmctld and slurmd (Debian's munge and slurm-wlm) started from
# a private folder, the array of shards and the merge job submitted by submit.sh as a user
# would, waited for, and the daemons stopped again. Needs root (slurmd runs the jobs as their
# user and starts them as root) and nothing else of the machine: its own munge key and socket,
# its own slurm.conf (SLURM_CONF), state and logs in WORK.
#
#   deploy/slurm/ci-test.sh WORK N SCENE SPP [neelab render flags…]
#
# Leaves WORK/out/shard-K.exr and WORK/merged.exr; exits non-zero (with the daemons' and the
# jobs' logs on stderr) if a job failed or the cluster did not come up within a minute.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
work="$(mkdir -p "$1" && cd "$1" && pwd)"; n="$2"; scene="$3"; spp="$4"; shift 4
: "${NEELAB:?the neelab binary to run}"
for tool in munged slurmctld slurmd sbatch scontrol; do
    command -v "$tool" >/dev/null || { echo "ci-test.sh: $tool not found (apt install munge slurm-wlm)" >&2; exit 2; }
done
[ "$(id -u)" = 0 ] || { echo "ci-test.sh: needs root (slurmd starts the jobs)" >&2; exit 2; }

node="$(hostname -s)"
mkdir -p "$work/munge" "$work/state" "$work/spool" "$work/logs"
chmod 700 "$work/munge"
# munged checks its key's and socket's folders are not writable by others.
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 600 "$work/munge/munge.key"
socket="$work/munge/munge.socket"

pids=()
dump_logs() {
    for f in "$work"/logs/* "$work"/*.log; do
        [ -f "$f" ] && { echo "----- $f" >&2; tail -n 40 "$f" >&2; }
    done
}
stop() {
    local rc=$?
    for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
    wait 2>/dev/null || true
    [ "$rc" = 0 ] || dump_logs
    exit "$rc"
}
trap stop EXIT

munged --force --foreground --key-file="$work/munge/munge.key" --socket="$socket" \
    --pid-file="$work/munge/munged.pid" --seed-file="$work/munge/munged.seed" \
    --log-file="$work/logs/munged.log" >"$work/logs/munged.out" 2>&1 &
pids+=($!)

cpus="$(nproc)"
memory_mb="$(awk '/MemTotal/ { print int($2 / 1024 / 2) }' /proc/meminfo)"
export SLURM_CONF="$work/slurm.conf"
# The least a cluster needs, with no cgroups (containers rarely allow them) and no accounting
# database: each shard a task of one CPU.
cat > "$SLURM_CONF" <<EOF
ClusterName=neelab-ci
SlurmctldHost=$node
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$socket
CredType=cred/munge
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/logs/slurmctld.log
SlurmdLogFile=$work/logs/slurmd.log
SlurmctldPort=$((20000 + RANDOM % 20000))
SlurmdPort=$((40000 + RANDOM % 20000))
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MpiDefault=none
MinJobAge=600
NodeName=$node CPUs=$cpus RealMemory=$memory_mb State=UNKNOWN
PartitionName=ci Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF

# munged first: slurmctld authenticates through it from its first call.
for _ in $(seq 50); do [ -S "$socket" ] && break; sleep 0.1; done
slurmctld -D -i -f "$SLURM_CONF" >"$work/logs/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" >"$work/logs/slurmd.out" 2>&1 &
pids+=($!)

up=""
for _ in $(seq 60); do
    if scontrol show node "$node" 2>/dev/null | grep -qE "State=IDLE"; then up=1; break; fi
    sleep 1
done
[ -n "$up" ] || { echo "ci-test.sh: the Slurm node did not come up within a minute" >&2; exit 1; }

cd "$work"
ids="$(NEELAB="$NEELAB" "$here/submit.sh" "$n" "$scene" "$spp" "$work/out" "$work/merged.exr" "$@")"
echo "$ids"
array="$(echo "$ids" | awk '{ print $2 }')"
merge="$(echo "$ids" | awk '{ print $4 }')"

state() { scontrol show job "$1" 2>/dev/null | grep -oE "JobState=[A-Z_]+" | sort -u | cut -d= -f2 | tr '\n' ' '; }
for _ in $(seq 600); do
    s="$(state "$merge")"
    case "$s" in
        *COMPLETED*) break ;;
        *FAILED*|*CANCELLED*|*TIMEOUT*|*NODE_FAIL*|*OUT_OF_MEMORY*|*DEADLINE*)
            echo "ci-test.sh: merge job $merge: $s (array: $(state "$array"))" >&2; exit 1 ;;
    esac
    # A failed shard leaves the merge pending forever (DependencyNeverSatisfied).
    if scontrol show job "$merge" 2>/dev/null | grep -q "DependencyNeverSatisfied"; then
        echo "ci-test.sh: a shard failed (array $array: $(state "$array")); the merge never ran" >&2; exit 1
    fi
    sleep 1
done
[ "$(state "$merge")" = "COMPLETED " ] || { echo "ci-test.sh: the merge did not finish in 10 minutes" >&2; exit 1; }
echo "array $array: $(state "$array"); merge $merge: COMPLETED"
