#!/usr/bin/env bash
# Two builds of the rig timed in one run: the round trip of the rig bench's real-time
# scenarios (1 kHz and 10 kHz, 5 s, the two-core layout of docs/performance.md "Timing"), the
# builds' runs interleaved for ROUNDS rounds (default 3). Prints each build's medians and the
# ratio B / A. The use: a change that must not cost round trip, or one controller build
# against another.
#
#   bash benches/ab.sh BIN_DIR_A BIN_DIR_B      # folders holding monitor, plant-proc, ctrl-proc
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -eq 2 ] || { echo "usage: bash benches/ab.sh BIN_DIR_A BIN_DIR_B" >&2; exit 2; }
rounds=${ROUNDS:-3}
out=target/bench-ab
rm -rf "$out"
mkdir -p "$out"
cert=$(pwd)/scenarios/cert_realistic_io.json
for b in A B; do
  dir=$([ $b = A ] && echo "$1" || echo "$2")
  for f in monitor plant-proc ctrl-proc; do
    [ -x "$dir/$f" ] || { echo "ab.sh: $dir/$f: no such executable" >&2; exit 2; }
  done
  for rate in 1000 10000; do
    timer=$((500000 / rate))
    # The plant's options: the typed [plant] table, or the plant_args list of builds before it
    # (whose plant-proc has no run-config).
    if "$dir/plant-proc" run-config --help >/dev/null 2>&1; then
      plant="timer = \"hybrid:$timer\"
[plant]
cpu = 0
fifo = 80
mlock = true"
    else
      plant="plant_args = [\"--timer\", \"hybrid:$timer\", \"--cpu\", \"0\", \"--fifo\", \"80\", \"--mlock\"]"
    fi
    cat > "$out/$b-$rate.toml" <<TOML
name = "ab_${b}_${rate}"
preset = "realistic"
mode = "realtime"
rate_hz = $rate
duration = 5.0
td = "sine:2:2"
monitor_cpu = 0
$plant
[controller]
command = ["$(cd "$dir" && pwd)/ctrl-proc", "run", "--wait", "busy", "--cpu", "1", "--cert", "$cert"]
TOML
  done
done
for i in $(seq 1 "$rounds"); do
  for b in A B; do
    dir=$([ $b = A ] && echo "$1" || echo "$2")
    for rate in 1000 10000; do
      "$dir/monitor" run --scenario "$out/$b-$rate.toml" --out "$out/$b-$rate-$i" >/dev/null 2>>"$out/stderr.log"
    done
  done
done
python3 - "$out" "$rounds" <<'PY'
import json, statistics, sys
out, rounds = sys.argv[1], int(sys.argv[2])
def fig(b, rate, path):
    vals = []
    for i in range(1, rounds + 1):
        s = json.load(open(f"{out}/{b}-{rate}-{i}/summary.json"))
        v = s
        for k in path:
            v = v[k]
        vals.append(v)
    return statistics.median(vals)
print(f"ab.sh: {rounds} interleaved rounds, medians")
print(f"{'figure':44} {'A':>10} {'B':>10} {'B / A':>7}")
for rate in (1000, 10000):
    for name, path, scale in [("round trip p50 (us)", ["round_trip_ns", "p50"], 1e-3),
                              ("round trip p99.9 (us)", ["round_trip_ns", "p99_9"], 1e-3),
                              ("period jitter p99 (us)", ["period_jitter_ns", "p99"], 1e-3),
                              ("sample gaps", ["sample_gaps"], 1)]:
        a, b = fig("A", rate, path) * scale, fig("B", rate, path) * scale
        r = f"{b / a:7.2f}" if a else "      -"
        print(f"{rate:>5} Hz {name:36} {a:10.2f} {b:10.2f} {r}")
PY
