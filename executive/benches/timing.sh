#!/usr/bin/env bash
# Timing benchmarks of multi-process runs, in one command on one machine (run as root for
# SCHED_FIFO; install Debian's rt-tests for the cyclictest row):
#   1. the multi-process lockstep speed of the 30 s disturbed helix, as a multiple of real time;
#   2. release latency at 1 kHz, SCHED_FIFO 80 on CPU 1: the executive's attitude task beside a
#      bare clock_nanosleep loop (`executive baseline`) and cyclictest, same period and priority.
# Usage: executive/benches/timing.sh [seconds per latency run, default 10]
set -euo pipefail
cd "$(dirname "$0")/../.."
secs=${1:-10}
cargo build --release -p executive -p plant --quiet
exe=target/release/executive
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

for i in 1 2 3; do
  "$exe" run --mode lockstep --scenario helix --disturbance --json > "$out/lockstep$i.json"
done
"$exe" baseline --duration "$secs" --json > "$out/baseline.json"
"$exe" run --mode realtime --duration "$secs" --json > "$out/realtime.json"
if command -v cyclictest > /dev/null; then
  cyclictest --mlockall --priority=80 --affinity=1 --threads=1 --interval=1000 --loops=$((secs * 1000)) \
    --quiet --histogram=10000 > "$out/cyclictest.txt" 2> /dev/null
fi

python3 - "$out" "$secs" <<'PY'
import json, os, sys
out, secs = sys.argv[1], sys.argv[2]
load = lambda name: json.load(open(os.path.join(out, name)))
print("== multi-process lockstep, 30 s disturbed helix")
for i in (1, 2, 3):
    r = load("lockstep%d.json" % i)
    print("  %.0f s flown in %.0f ms wall: %.0fx real time (digest %s...)"
          % (r["flown_s"], r["wall_s"] * 1000, r["speed_x_realtime"], r["trajectory_digest"][:16]))
row = "  %-44s %8s %8s %8s %8s  %s"
print("== latency at 1 kHz, %s s each (us)" % secs)
print(row % ("", "p50", "p99", "p99.9", "max", "late"))
b = load("baseline.json"); d = b["latency_us"]
print(row % ("bare clock_nanosleep loop (%s %d)" % (b["policy"], b["priority"]), d["p50"], d["p99"], d["p999"], d["max"],
             "%d past the deadline" % b["over_deadline"]))
r = load("realtime.json"); t = r["timing"]; a = t["attitude"]
d = a["release_latency_us"]
print(row % ("executive: attitude release latency", d["p50"], d["p99"], d["p999"], d["max"],
             "%d misses, %d skipped of %d" % (a["deadline_misses"], a["skipped"], a["releases"])))
for key, label in (("state_to_command_us", "state k published -> command k sent"),
                   ("sensor_to_actuator_us", "sensor-to-actuator (plant takes command k)")):
    d = t[key]
    print(row % (label, d["p50"], d["p99"], d["p999"], d["max"], ""))
path = os.path.join(out, "cyclictest.txt")
if os.path.exists(path):
    counts = {}
    for line in open(path):
        parts = line.split()
        if len(parts) == 2 and parts[0].isdigit():
            counts[int(parts[0])] = int(parts[1])
    total, seen, q = sum(counts.values()), 0, {}
    for us in sorted(counts):
        seen += counts[us]
        for name, f in (("p50", .5), ("p99", .99), ("p999", .999)):
            if name not in q and seen >= f * total:
                q[name] = us
    top = max(u for u, n in counts.items() if n)
    late = sum(n for u, n in counts.items() if u > 500)
    print(row % ("cyclictest (SCHED_FIFO 80, CPU 1)", q["p50"], q["p99"], q["p999"], top, "%d past 500 us" % late))
else:
    print("  cyclictest: not installed (apt-get install rt-tests)")
PY
