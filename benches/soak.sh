#!/usr/bin/env bash
# Soak: one long run at 1 kHz (SOAK_RATE) (the certified PDC, 2 Hz steering), with the resident memory of
# plant-proc, ctrl-proc and the monitor sampled every SOAK_EVERY s (default 10). Not a test: a
# real-time soak takes SOAK_SECONDS (default 1800: 30 minutes). SOAK_MODE=lockstep runs the same
# simulated time as fast as the loop goes, recording every sample (SOAK_RECORD_EVERY, default 1
# in lockstep, 100 in real time): the monitor's memory with the recording streaming and its
# analysis copy at its cap.
#   bash benches/soak.sh                                               # 30 min real time
#   SOAK_MODE=lockstep SOAK_SECONDS=3000 SOAK_EVERY=2 bash benches/soak.sh   # 3 M samples
# Writes out/soak/: summary.json, rss.csv, soak.txt
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${SOAK_SECONDS:-1800}
mode=${SOAK_MODE:-realtime}
every=${SOAK_EVERY:-10}
rate=${SOAK_RATE:-1000}
if [ "$mode" = lockstep ]; then record=${SOAK_RECORD_EVERY:-1}; else record=${SOAK_RECORD_EVERY:-100}; fi
out=out/soak
bash .ci/setup
cargo build --release -q -p monitor -p ctrl-proc -p plant-proc
rm -rf "$out"
mkdir -p "$out"
cat > "$out/soak.toml" <<TOML
name = "soak"
preset = "realistic"
mode = "$mode"
rate_hz = $rate
duration = $secs
td = "sine:2:2"
# Counts, gaps and latencies cover every sample; the files every record_every-th.
record_every = $record

[controller]
command = ["{bin}/ctrl-proc", "run", "--cert", "$PWD/scenarios/cert_realistic_io.json"]
TOML
target/release/monitor run --scenario "$out/soak.toml" --out "$out/run" > "$out/monitor.txt" 2>&1 &
mon=$!
rss() { awk '/VmRSS/ {print $2}' "/proc/$1/status" 2>/dev/null || echo 0; }
echo "t_s,plant_kb,ctrl_kb,monitor_kb" > "$out/rss.csv"
t=0
while kill -0 "$mon" 2>/dev/null; do
  plant=$(pgrep -n -P "$mon" -f "plant-proc run-config" || true)
  ctrl=$(pgrep -n -f "ctrl-proc run --cert $PWD/scenarios/cert_realistic_io.json" || true)
  if [ -n "$plant" ] && [ -n "$ctrl" ]; then
    echo "$t,$(rss "$plant"),$(rss "$ctrl"),$(rss "$mon")" >> "$out/rss.csv"
  fi
  sleep "$every"
  t=$((t + every))
done
wait "$mon" || true
python3 - "$out" <<'PY'
import csv, json, sys
out = sys.argv[1]
s = json.load(open(f"{out}/run/summary.json"))
rows = list(csv.DictReader(open(f"{out}/rss.csv")))
lines = [f"soak: {s['samples']} samples in {s['samples'] / s['rate_hz']:.0f} s at {s['rate_hz']:.0f} Hz",
         f"soak: sample gaps {s['sample_gaps']}, command gaps {s['command_gaps']}, overruns {s['overruns']}, "
         f"watchdog events {s['watchdog_events']}, late commands {s['late_commands']}; analysed every {s['analysed_every']}",
         f"soak: round trip p50 {s['round_trip_ns']['p50']/1e3:.1f} us p99.9 {s['round_trip_ns']['p99_9']/1e3:.1f} us max {s['round_trip_ns']['max']/1e3:.0f} us; "
         f"period jitter p99 {s['period_jitter_ns']['p99']/1e3:.1f} us max {s['period_jitter_ns']['max']/1e3:.0f} us"]
if len(rows) >= 2:
    for k in ("plant_kb", "ctrl_kb", "monitor_kb"):
        a, b = int(rows[0][k]), int(rows[-1][k])
        lines.append(f"soak: {k[:-3]} resident memory {a} KB at {rows[0]['t_s']} s, {b} KB at "
                     f"{rows[-1]['t_s']} s ({b - a:+d} KB)")
open(f"{out}/soak.txt", "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
PY
