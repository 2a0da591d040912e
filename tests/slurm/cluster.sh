#!/usr/bin/env bash
# A campaign on real batch schedulers. A one-node Slurm cluster (Debian's slurm-wlm and munge:
# munged, slurmctld and slurmd started on this machine) runs a small campaign as a job array of
# `--shard K/3` tasks submitted with sbatch; GNU parallel runs the same three shards; each merge
# must equal the campaign run whole, row for row, but the machine times (wall_s,
# round_trip_p9999_us). The cluster is stopped at the end, whatever happened. Root only (it
# installs packages and starts daemons); elsewhere it says so and exits 0.
#
#   bash tests/slurm/cluster.sh [BIN_DIR]      # BIN_DIR holds monitor, plant-proc, ctrl-proc
#                                              # (default target/debug)
set -euo pipefail
cd "$(dirname "$0")/../.."
root=$(pwd)
bin=${1:-$root/target/debug}
if [ "$(id -u)" != 0 ]; then
  echo "cluster.sh: skipped: it needs root (it installs slurm-wlm, munge and parallel and starts their daemons)"
  exit 0
fi
for f in monitor plant-proc ctrl-proc; do
  [ -x "$bin/$f" ] || { echo "cluster.sh: $bin/$f: no such executable (cargo build first)" >&2; exit 2; }
done
if ! command -v sbatch >/dev/null || ! command -v munged >/dev/null || ! command -v parallel >/dev/null; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge parallel >/dev/null
fi

w=$root/target/slurm
rm -rf "$w"
mkdir -p "$w/spool" "$w/state" "$w/log" "$w/munge"
scen=$root/scenarios
cat > "$w/mini.toml" <<EOF
name = "mini"
duration = 4.0
excitation_end = 2.0
realtime_sample = 0

[grid]
tau = [0.001, 0.05]
eps = [0.5]
jump = true
placement = ["measurement"]

[[controller]]
name = "pdc"
command = ["{bin}/ctrl-proc", "run", "--cert", "$scen/cert_realistic_io.json"]
certificate = "$scen/cert_realistic_io.json"

[[controller]]
name = "pid_ref"
command = ["{bin}/ctrl-proc", "run", "--gains", "$scen/pid_ref.toml"]
EOF

# munge: a key of this run's own, its socket and state under $w.
dd if=/dev/urandom of="$w/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$w/munge/munge.key"
sock=$w/munge/munge.socket
munged --force --key-file "$w/munge/munge.key" --socket "$sock" \
  --pid-file "$w/munge/munged.pid" --log-file "$w/log/munged.log" --seed-file "$w/munge/seed"

export SLURM_CONF=$w/slurm.conf
cat > "$SLURM_CONF" <<EOF
ClusterName=rig
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$sock
CredType=cred/munge
MpiDefault=none
MailProg=/bin/true
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
ReturnToService=2
SlurmctldPidFile=$w/slurmctld.pid
SlurmdPidFile=$w/slurmd.pid
SlurmdSpoolDir=$w/spool
StateSaveLocation=$w/state
SlurmctldLogFile=$w/log/slurmctld.log
SlurmdLogFile=$w/log/slurmd.log
NodeName=localhost CPUs=$(nproc) State=UNKNOWN
PartitionName=rig Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF

stop() {
  for p in slurmd slurmctld; do
    [ -f "$w/$p.pid" ] && kill "$(cat "$w/$p.pid")" 2>/dev/null || true
  done
  [ -f "$w/munge/munged.pid" ] && kill "$(cat "$w/munge/munged.pid")" 2>/dev/null || true
}
trap stop EXIT
slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
for _ in $(seq 1 60); do
  sinfo -h -o %T 2>/dev/null | grep -qE '^idle' && break
  sleep 1
done
sinfo -h -o "%P %T %C" | sed 's/^/cluster.sh: sinfo: /'

# The campaign whole, for the comparison.
"$bin/monitor" campaign --spec "$w/mini.toml" --jobs 2 --out "$w/whole" >/dev/null 2>"$w/log/whole.log"

# The job array: one shard per task, each into its own folder.
cat > "$w/shard.sh" <<EOF
#!/bin/bash
#SBATCH --job-name=eps-campaign
#SBATCH --array=1-3
#SBATCH --cpus-per-task=1
#SBATCH --output=$w/log/shard-%a.log
exec "$bin/monitor" campaign --spec "$w/mini.toml" --jobs 1 \\
    --shard "\$SLURM_ARRAY_TASK_ID/3" --out "$w/shards/\$SLURM_ARRAY_TASK_ID"
EOF
job=$(sbatch --parsable --wait "$w/shard.sh")
echo "cluster.sh: sbatch job $job done: $(ls "$w/shards" | tr '\n' ' ')"
"$bin/monitor" campaign merge --out "$w/merged-slurm" "$w/shards/1" "$w/shards/2" "$w/shards/3" >/dev/null

# GNU parallel: the same three shards.
parallel -j 3 "$bin/monitor" campaign --spec "$w/mini.toml" --jobs 1 \
  --shard {}/3 --out "$w/parallel/{}" ::: 1 2 3 >/dev/null 2>"$w/log/parallel.log"
"$bin/monitor" campaign merge --out "$w/merged-parallel" "$w/parallel/1" "$w/parallel/2" "$w/parallel/3" >/dev/null

# Row for row, but the machine times.
same() {
  python3 - "$w/whole/runs.csv" "$1/runs.csv" <<'PY'
import csv, sys
def table(p):
    rows = list(csv.reader(open(p)))
    keep = [i for i, h in enumerate(rows[0]) if h not in ("wall_s", "round_trip_p9999_us")]
    return [[r[i] for i in keep] for r in rows]
a, b = table(sys.argv[1]), table(sys.argv[2])
if a != b or len(a) != 9:
    print(f"cluster.sh: {sys.argv[2]} differs from the whole campaign ({len(b) - 1} rows, {len(a) - 1} whole)")
    sys.exit(1)
PY
}
same "$w/merged-slurm"
same "$w/merged-parallel"
echo "cluster.sh: 8 cells: the Slurm job array's merge and GNU parallel's merge equal the whole campaign"
