#!/usr/bin/env bash
# Timing benchmarks of multi-process runs, in one command on one machine (run as root for
# SCHED_FIFO; install Debian's rt-tests for the cyclictest column):
#   1. the multi-process lockstep speed of the 30 s disturbed helix, as a multiple of real time;
#   2. release latency at 1 kHz, SCHED_FIFO 80 on CPU 1: the executive's attitude task beside a
#      bare clock_nanosleep loop (`executive baseline`) and cyclictest, same period and priority.
# Usage: executive/benches/timing.sh [seconds per latency run, default 10]
set -euo pipefail
cd "$(dirname "$0")/../.."
secs=${1:-10}
cargo build --release --workspace --quiet
exe=target/release/executive

echo "== multi-process lockstep, 30 s disturbed helix (3 runs)"
for _ in 1 2 3; do
  "$exe" run --mode lockstep --scenario helix --disturbance --json | python3 -c '
import json, sys
r = json.load(sys.stdin)
print(f"  {r[\"flown_s\"]:.0f} s flown in {r[\"wall_s\"]*1000:.0f} ms wall: {r[\"speed_x_realtime\"]:.0f}x real time, digest {r[\"trajectory_digest\"][:16]}")'
done

row() { printf '  %-40s %8s %8s %8s %8s %8s\n' "$@"; }
echo "== release latency at 1 kHz, ${secs} s each (µs)"
row "" p50 p99 p99.9 max ">1ms"
"$exe" baseline --duration "$secs" --json | python3 -c '
import json, sys
r = json.load(sys.stdin); d = r["latency_us"]
print("  %-40s %8.1f %8.1f %8.1f %8.1f %8d" % (f"bare clock_nanosleep ({r[\"policy\"]} {r[\"priority\"]})", d["p50"], d["p99"], d["p999"], d["max"], r["over_one_period"]))'
"$exe" run --mode realtime --duration "$secs" --json | python3 -c '
import json, sys
r = json.load(sys.stdin); t = r["timing"]
a = t["attitude"]; d = a["release_latency_us"]
print("  %-40s %8.1f %8.1f %8.1f %8.1f %8s" % ("executive attitude task", d["p50"], d["p99"], d["p999"], d["max"], f"{a[\"deadline_misses\"]}m/{a[\"skipped\"]}s"))
s = t["sensor_to_actuator_us"]
print("  %-40s %8.1f %8.1f %8.1f %8.1f" % ("sensor-to-actuator (state k -> command k)", s["p50"], s["p99"], s["p999"], s["max"]))
c = t["state_to_command_us"]
print("  %-40s %8.1f %8.1f %8.1f %8.1f" % ("state k published -> command k sent", c["p50"], c["p99"], c["p999"], c["max"]))'
if command -v cyclictest >/dev/null; then
  cyclictest --mlockall --priority=80 --affinity=1 --threads=1 --interval=1000 --loops=$((secs * 1000)) \
    --quiet --histogram=10000 2>/dev/null | python3 -c '
import sys
counts = {}
for line in sys.stdin:
    parts = line.split()
    if len(parts) == 2 and parts[0].isdigit():
        counts[int(parts[0])] = int(parts[1])
total = sum(counts.values()); seen = 0; q = {}
for us in sorted(counts):
    seen += counts[us]
    for name, f in (("p50", .5), ("p99", .99), ("p999", .999)):
        if name not in q and seen >= f * total:
            q[name] = us
mx = max(u for u, n in counts.items() if n)
over = sum(n for u, n in counts.items() if u > 1000)
print("  %-40s %8d %8d %8d %8d %8d" % ("cyclictest (SCHED_FIFO 80)", q["p50"], q["p99"], q["p999"], mx, over))'
else
  echo "  cyclictest: not installed (apt-get install rt-tests)"
fi
