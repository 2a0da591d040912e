#!/usr/bin/env bash
# The highest real-time rate that runs RATE_SECONDS (default 60) without an overrun:
# one rig run per rate and controller wait mode, certified PDC, 2 Hz steering, in the two-core
# layout of docs/performance.md "Timing" (LAYOUT=pinned: controller alone on CPU 1, plant at SCHED_FIFO 80
# with mlockall, spinning the last half period, and the monitor on CPU 0) or unpinned with the
# default timer (LAYOUT=free).
#   bash benches/max_rate.sh        # writes out/max-rate/report.txt and one run folder per cell
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${RATE_SECONDS:-60}
rates=${RATES:-"250 500 1000 2000 5000 10000"}
layout=${LAYOUT:-pinned}
case "$layout" in
  pinned) monitor_cpu="monitor_cpu = 0"
          plant_os='cpu = 0
fifo = 80
mlock = true'
          ctrl_cpu='"--cpu", "1", ' ;;
  free)   monitor_cpu=""; plant_os=""; ctrl_cpu="" ;;
  *) echo "max_rate.sh: LAYOUT '$layout': expected pinned or free" >&2; exit 2 ;;
esac
out=out/max-rate
bash .ci/setup
cargo build --release -q -p monitor -p ctrl-proc -p plant-proc
rm -rf "$out"
mkdir -p "$out"
echo "rate_hz,wait,overruns,sample_gaps,watchdog_events,late_commands,jitter_p99_us,rtt_p50_us" > "$out/report.csv"
for wait in busy event; do
  for rate in $rates; do
    # Pinned: the plant spins the last half of each period (waking from idle is what costs a
    # virtual machine most); free: the default hybrid timer (50 us).
    if [ "$layout" = pinned ]; then
      timer="timer = \"hybrid:$((500000 / rate))\""
      plant_table="[plant]
$plant_os"
    else
      timer=""
      plant_table=""
    fi
    cat > "$out/${wait}_${rate}.toml" <<TOML
name = "max_rate_${wait}_${rate}"
preset = "realistic"
mode = "realtime"
rate_hz = $rate
duration = $secs
td = "sine:2:2"
record_every = $(( rate >= 200 ? rate / 100 : 1 ))
$monitor_cpu
$timer

$plant_table

[controller]
command = ["{bin}/ctrl-proc", "run", "--wait", "$wait", ${ctrl_cpu}"--cert", "$PWD/scenarios/cert_realistic_io.json"]
TOML
    target/release/monitor run --scenario "$out/${wait}_${rate}.toml" --out "$out/${wait}_${rate}" > /dev/null 2>&1 || true
    python3 - "$out/${wait}_${rate}/summary.json" "$rate" "$wait" >> "$out/report.csv" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
print(f"{sys.argv[2]},{sys.argv[3]},{s['overruns']},{s['sample_gaps']},{s['watchdog_events']},"
      f"{s['late_commands']},{s['period_jitter_ns']['p99']/1e3:.1f},{s['round_trip_ns']['p50']/1e3:.1f}")
PY
  done
done
python3 - "$out" "$secs" "$layout" <<'PY'
import csv, sys
out, secs = sys.argv[1], sys.argv[2]
rows = list(csv.DictReader(open(f"{out}/report.csv")))
lines = []
for wait in ("busy", "event"):
    ok = [int(r["rate_hz"]) for r in rows if r["wait"] == wait and r["overruns"] == "0" and r["sample_gaps"] == "0"]
    best = f"{max(ok)} Hz" if ok else "none of the rates tried"
    lines.append(f"max-rate ({sys.argv[3]} layout): controller --wait {wait}: highest rate with no overrun over {secs} s: {best}")
for r in rows:
    lines.append("max-rate: " + ", ".join(f"{k} {v}" for k, v in r.items()))
open(f"{out}/report.txt", "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
PY
