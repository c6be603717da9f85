#!/usr/bin/env bash
# The study as a real Slurm job array, on this machine: Debian's slurm-wlm and munge as a
# single-node cluster (munged, slurmctld and slurmd started here, stopped on exit), a small
# grid submitted as `sbatch --array` over `--shard K/N` (scripts/slurm/study.sbatch), the
# shards merged, and the merged episodes.csv compared with a one-machine run of the same grid,
# outside the timing columns. Exit 0 only if they are the same.
#
#   bash scripts/slurm/test-array.sh            # 4 array tasks
#   SHARDS=8 bash scripts/slurm/test-array.sh
#
# Needs root (it installs the packages when missing and starts the daemons) and no systemd.
# Everything it writes is under target/slurm/.
set -euo pipefail
cd "$(dirname "$0")/../.."
root=$PWD
work=$root/target/slurm
shards=${SHARDS:-4}
grid=(--cases 1,4,6 --dist-seeds 2 --schedule-seeds 8)

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    if [ "$(id -u)" -ne 0 ]; then
        echo "needs slurm-wlm and munge: sudo apt-get install -y slurm-wlm munge" >&2
        exit 1
    fi
    export DEBIAN_FRONTEND=noninteractive
    # The package lists may be missing or stale on a fresh machine.
    apt-get install -y -q slurm-wlm munge >/dev/null \
        || { apt-get update -q >/dev/null && apt-get install -y -q slurm-wlm munge >/dev/null; }
fi

rm -rf "$work" && mkdir -p "$work"/{state,spool,log,out}
host=$(hostname -s)
cpus=$(nproc)
export SLURM_CONF=$work/slurm.conf
cat >"$SLURM_CONF" <<CONF
ClusterName=tandem-test
SlurmctldHost=$host
SlurmUser=root
SlurmctldPort=6917
SlurmdPort=6918
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
# No cgroups on these machines: plain process tracking, no CPU binding.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
MpiDefault=none
ReturnToService=2
MailProg=/bin/true
# Cores only: with memory as a resource and none declared, array tasks run one at a time.
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=main Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF

stop() {
    for pid in "$work/slurmd.pid" "$work/slurmctld.pid"; do
        [ -f "$pid" ] && kill "$(cat "$pid")" 2>/dev/null || true
    done
    [ -n "${munge_pid:-}" ] && kill "$munge_pid" 2>/dev/null || true
}
trap stop EXIT

# munged wants the run directory systemd would make. One already running is used as it is.
if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
    install -d -o munge -g munge -m 0755 /run/munge
    runuser -u munge -- /usr/sbin/munged
    munge_pid=$(cat /run/munge/munged.pid)
fi
slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
for _ in $(seq 60); do
    sinfo -h -o '%t' 2>/dev/null | grep -qE '^(idle|mix|alloc)' && break
    sleep 1
done
sinfo

cargo build --release --quiet
# A copy, so that a rebuild cannot swap the binary under a running array.
cp target/release/tandem "$work/tandem"
export TANDEM=$work/tandem

echo "== submitting $shards array tasks"
job=$(sbatch --parsable --array=0-$((shards - 1)) --cpus-per-task=1 --chdir="$root" \
    --output="$work/out/%A_%a.out" scripts/slurm/study.sbatch "$work/array" "${grid[@]}")
echo "job $job"
# No accounting here, so no sacct: wait until squeue no longer lists the job.
for _ in $(seq 600); do
    [ -z "$(squeue -h -j "$job" 2>/dev/null)" ] && break
    sleep 1
done
if [ -n "$(squeue -h -j "$job" 2>/dev/null)" ]; then
    echo "the array did not finish within 10 minutes" >&2
    squeue
    exit 1
fi
for k in $(seq 0 $((shards - 1))); do
    if [ ! -s "$work/array/shard-$k/episodes.csv" ]; then
        echo "array task $k wrote no episodes.csv; its log:" >&2
        cat "$work/out/${job}_$k.out" >&2 || true
        exit 1
    fi
done

"$TANDEM" study merge "$work"/array/shard-* --out "$work/merged" >/dev/null
"$TANDEM" study "${grid[@]}" --out "$work/single" --quiet >/dev/null

python3 - "$work/merged/episodes.csv" "$work/single/episodes.csv" "$shards" <<'PY'
import csv, sys
timing = {"solve_ms_p50", "solve_ms_max", "wall_ms"}
def rows(path):
    with open(path, newline="") as f:
        r = csv.DictReader(f)
        keep = [c for c in r.fieldnames if c not in timing]
        return keep, sorted(tuple(row[c] for c in keep) for row in r)
cols_m, merged = rows(sys.argv[1])
cols_s, single = rows(sys.argv[2])
assert cols_m == cols_s, f"columns differ: {cols_m} / {cols_s}"
if merged != single:
    only_m = set(merged) - set(single)
    only_s = set(single) - set(merged)
    print(f"DIFFERENT: {len(merged)} merged rows, {len(single)} single; "
          f"{len(only_m)} only merged, {len(only_s)} only single", file=sys.stderr)
    sys.exit(1)
print(f"same: {len(merged)} episodes from {sys.argv[3]} Slurm array tasks, merged, equal the "
      f"one-machine run in all {len(cols_m)} columns outside the timing ones")
PY
