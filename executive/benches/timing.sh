#!/usr/bin/env bash
# Timing benchmarks of multi-process runs, in one command on one machine (run as root for
# SCHED_FIFO; install Debian's rt-tests for the cyclictest row). Side by side, in one run:
#   1. speed: the in-process loop and the multi-process lockstep, 30 s disturbed helix, and the
#      lockstep tick against the raw round trip each run measures after its flight;
#   2. the raw iceoryx2 round trip (bus/benches/hop.rs, busy-polling both ends);
#   3. release latency at 1 kHz, SCHED_FIFO 80 on CPU 1: cyclictest, a bare clock_nanosleep loop
#      (`executive baseline`), and the executive's attitude task in each release mode:
#        time     the clock releases frame k at tick k + 500 us, the plant applies the newest
#                 command at its next tick (the behaviour before sensor release and scheduled
#                 actuation);
#        hybrid   the same, each sleep (the dispatcher's and the plant's) finished by a spin;
#        sensor   state k's arrival releases frame k, command k takes effect 200 us after state k
#                 (the defaults); and the same with the plant's hybrid wait;
#      with, per mode, state k published -> command k sent, sensor -> actuator, the CPU time the
#      dispatcher spends spinning, and the commands that missed their actuation instant.
#   4. the cause sampler's cost: three runs with it (the default) interleaved with three without
#      (`realtime.cause_sampler = false`): its CPU time a second, attitude p99 of each, and the
#      share of late releases it explained;
#   5. with a third argument `load`: the latency rows again, with stress-ng loading CPU 0 (one
#      CPU hog, one memory thrasher, one I/O syncer: the other CPU than the dispatcher's, as
#      cyclictest users profile under load; apt-get install stress-ng), beside the quiet ones.
# Prints a table and writes the same as JSON (TIMING_JSON, default target/timing.json).
# Usage: executive/benches/timing.sh [seconds per latency run, default 10] [spin us, default 100] [load]
set -euo pipefail
cd "$(dirname "$0")/../.."
secs=${1:-10}
spin=${2:-100}
under_load=${3:-}
if [ -n "$under_load" ] && [ "$under_load" != load ]; then echo "timing.sh: third argument: \`load\` or nothing, not \`$under_load\`" >&2; exit 2; fi
if [ -n "$under_load" ] && ! command -v stress-ng > /dev/null; then echo "timing.sh: load needs stress-ng (apt-get install stress-ng)" >&2; exit 2; fi
json_out=${TIMING_JSON:-target/timing.json}
cargo build --release -p executive -p participants --quiet
exe=target/release/executive
out=$(mktemp -d)
stress=
trap '[ -n "$stress" ] && kill "$stress" 2> /dev/null; rm -rf "$out"' EXIT

cat > "$out/time.toml" <<EOF
[plant]
actuation = "latest"
[schedule]
release = "time"
EOF
cat > "$out/hybrid.toml" <<EOF
[plant]
actuation = "latest"
[schedule]
release = "time"
[realtime]
spin_us = $spin
participant_spin_us = $spin
EOF
echo "" > "$out/sensor.toml"
cat > "$out/sensor-hybrid.toml" <<EOF
[realtime]
participant_spin_us = $spin
EOF

for i in 1 2 3 4 5; do
  "$exe" sim --scenario helix --disturbance --json > "$out/sim$i.json"
  start=$(date +%s%N); "$exe" sim --scenario helix --disturbance --json > /dev/null; end=$(date +%s%N)
  echo $(( (end - start) / 1000 )) > "$out/sim$i.us"
  "$exe" run --mode lockstep --scenario helix --disturbance --json > "$out/lockstep$i.json"
done
cargo bench -p bus --bench hop --quiet -- --warm-up-time 1 --measurement-time 3 > "$out/hop.txt" 2>&1 || true
# The latency rows, their files named with suffix $1.
latency_rows() {
  if command -v cyclictest > /dev/null; then
    cyclictest --mlockall --priority=80 --affinity=1 --threads=1 --interval=1000 --loops=$((secs * 1000)) \
      --quiet --histogram=10000 > "$out/cyclictest$1.txt" 2> /dev/null
  fi
  "$exe" baseline --duration "$secs" --json > "$out/baseline$1.json"
  for mode in time hybrid sensor sensor-hybrid; do
    "$exe" run --mode realtime --duration "$secs" --config "$out/$mode.toml" --json > "$out/run-$mode$1.json" || true
  done
}
latency_rows ""
printf '[realtime]\ncause_sampler = false\n' > "$out/no-sampler.toml"
for i in 1 2 3; do
  "$exe" run --mode realtime --duration "$secs" --config "$out/no-sampler.toml" --json > "$out/sampler-off$i.json" || true
  "$exe" run --mode realtime --duration "$secs" --json > "$out/sampler-on$i.json" || true
done
if [ -n "$under_load" ]; then
  stress-ng --cpu 1 --vm 1 --vm-bytes 256M --io 1 --taskset 0 --timeout $((secs * 10))s --quiet &
  stress=$!
  sleep 1
  latency_rows -load
  kill "$stress" 2> /dev/null; wait "$stress" 2> /dev/null || true; stress=
fi

python3 - "$out" "$secs" "$spin" "$json_out" "$under_load" <<'PY'
import json, os, re, sys
out, secs, spin, json_out, under_load = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], sys.argv[5]
load = lambda name: json.load(open(os.path.join(out, name)))
result = {"seconds_per_run": secs, "spin_us": spin}

print("== speed, 30 s disturbed helix")
sims = [int(open(os.path.join(out, "sim%d.us" % i)).read()) for i in range(1, 6)]
result["in_process_x_realtime"] = [30e6 / us for us in sims]
print("  in-process (executive sim, whole process): %s x real time" % ", ".join("%.0f" % (30e6 / us) for us in sims))
lock = [load("lockstep%d.json" % i) for i in range(1, 6)]
result["lockstep_x_realtime"] = [r["speed_x_realtime"] for r in lock]
same = all(r["trajectory_digest"] == load("sim1.json")["trajectory_digest"] for r in lock)
print("  multi-process lockstep: %s x real time (digest %s sim's)"
      % (", ".join("%.0f" % r["speed_x_realtime"] for r in lock), "equal to" if same else "DIFFERENT FROM"))
ticks = [r["timing"].get("lockstep_tick_us") for r in lock]
ratios = [r["timing"].get("lockstep_tick_vs_round_trip") for r in lock]
if all(v is not None for v in ticks + ratios):
    result["lockstep_tick_us"] = ticks
    result["lockstep_round_trip_p50_us"] = [r["timing"]["round_trip_us"]["p50"] for r in lock]
    result["lockstep_tick_vs_round_trip"] = ratios
    print("  lockstep tick: %s us = %s x the raw round trip measured after each (p50 %s us); median %.2f x"
          % (", ".join("%.2f" % v for v in ticks), ", ".join("%.2f" % v for v in ratios),
             ", ".join("%.2f" % v for v in result["lockstep_round_trip_p50_us"]), sorted(ratios)[len(ratios) // 2]))

hop = open(os.path.join(out, "hop.txt")).read()
m = re.search(r"time:\s+\[\s*[0-9.]+\s*\S+\s+([0-9.]+)\s*(ns|µs|us)", hop)
if m:
    rt = float(m.group(1)) * (1e-3 if m.group(2) == "ns" else 1.0)
    result["iceoryx2_round_trip_us"] = rt
    print("== raw iceoryx2 round trip (ping-pong, busy-polling): %.2f us, %.2f us per hop" % (rt, rt / 2))
else:
    print("== raw iceoryx2 round trip: not measured (cargo bench -p bus --bench hop failed)")

row = "  %-34s %8s %8s %8s %9s  %s"

def latency_section(suffix, title, result):
    print("== latency at 1 kHz, %d s each (us)%s" % (secs, title))
    print(row % ("", "p50", "p99", "p99.9", "max", ""))
    path = os.path.join(out, "cyclictest%s.txt" % suffix)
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
        q["max"] = max(u for u, n in counts.items() if n)
        result["cyclictest_us"] = q
        print(row % ("cyclictest (SCHED_FIFO 80, CPU 1)", q["p50"], q["p99"], q["p999"], q["max"], "wake-up latency"))
    else:
        print("  cyclictest: not installed (apt-get install rt-tests)")
    b = load("baseline%s.json" % suffix); d = b["latency_us"]
    result["bare_loop_us"] = d
    print(row % ("bare clock_nanosleep loop", "%.1f" % d["p50"], "%.1f" % d["p99"], "%.1f" % d["p999"], "%.1f" % d["max"], "wake-up latency"))
    if b.get("round_trip_us"):
        rt = b["round_trip_us"]
        result["baseline_round_trip_us"] = rt
        print(row % ("raw round trip, two processes", "%.2f" % rt["p50"], "%.2f" % rt["p99"], "%.2f" % rt["p999"], "%.2f" % rt["max"], "executive baseline, busy-polling"))
    f = lambda d, k: "%.1f" % d[k] if d else "-"
    result["modes"] = {}
    for mode in ("time", "hybrid", "sensor", "sensor-hybrid"):
        try:
            r = load("run-%s%s.json" % (mode, suffix))
        except (ValueError, FileNotFoundError):
            print("  %s: the run failed" % mode)
            continue
        t, a = r["timing"], r["actuation"]
        att = t["attitude"]
        m = {
            "release_latency_us": att["release_latency_us"],
            "deadline_misses": att["deadline_misses"], "skipped": att["skipped"], "releases": att["releases"],
            "state_to_command_us": t["state_to_command_us"], "sensor_to_actuator_us": t["sensor_to_actuator_us"],
            "dispatcher_spin_ms_per_s": t["sensor_spin_ms_per_s"] if t["sensor_spin_ms_per_s"] is not None else (spin if mode == "hybrid" else 0.0),
            "plant_spin_ms_per_s": spin if mode in ("hybrid", "sensor-hybrid") else 0.0,
            "late_commands": a["late_commands"], "diverged_at_cycle": a["diverged_at_cycle"],
        }
        result["modes"][mode] = m
        print("  -- %s" % mode)
        rl = att["release_latency_us"]
        print(row % ("attitude release latency", f(rl, "p50"), f(rl, "p99"), f(rl, "p999"), f(rl, "max"),
                     "%d misses, %d skipped of %d" % (att["deadline_misses"], att["skipped"], att["releases"])))
        d = t["state_to_command_us"]
        print(row % ("state k published -> command k sent", f(d, "p50"), f(d, "p99"), f(d, "p999"), f(d, "max"), ""))
        d = t["sensor_to_actuator_us"]
        late = "" if a["delay_us"] is None else "%d late commands (diverged at %s)" % (a["late_commands"], a["diverged_at_cycle"])
        print(row % ("sensor -> actuator", f(d, "p50"), f(d, "p99"), f(d, "p999"), f(d, "max"), late))
        print("  %-34s dispatcher %.1f ms/s (%s), plant %s ms/s (bound: its spin per tick)"
              % ("CPU time spinning", m["dispatcher_spin_ms_per_s"], "measured" if mode.startswith("sensor") else "bound: its spin per frame", m["plant_spin_ms_per_s"]))

latency_section("", "", result)

print("== the cause sampler's cost: %d s runs, three without it interleaved with three with it" % secs)
def runs(kind):
    found = []
    for i in (1, 2, 3):
        try:
            found.append(load("sampler-%s%d.json" % (kind, i)))
        except (ValueError, FileNotFoundError):
            print("  sampler %s run %d failed" % (kind, i))
    return found
off, on = runs("off"), runs("on")
p99 = lambda rs: [r["timing"]["attitude"]["release_latency_us"]["p99"] for r in rs]
def explained(c):
    unexplained = sum(row["count"] for row in c["table"] if row["cause"].endswith("unexplained"))
    return 100.0 * (1 - unexplained / c["late_releases"]) if c["late_releases"] else 100.0
causes = [r["timing"]["causes"] for r in on if r["timing"].get("causes")]
sampler = {"attitude_p99_without_us": p99(off), "attitude_p99_with_us": p99(on),
           "sampler_cpu_ms_per_s": [c["sampler_cpu_ms_per_s"] for c in causes],
           "late_releases": [c["late_releases"] for c in causes], "explained_percent": [explained(c) for c in causes]}
result["cause_sampler"] = sampler
print("  attitude p99 without: %s us | with: %s us" % (", ".join("%.1f" % v for v in p99(off)), ", ".join("%.1f" % v for v in p99(on))))
if off and on:
    med = sorted(p99(on))[len(on) // 2]
    print("  median with %.1f us, %s the runs without (%.1f to %.1f us)" % (med, "inside" if min(p99(off)) <= med <= max(p99(off)) else ("below" if med < min(p99(off)) else "ABOVE"), min(p99(off)), max(p99(off))))
budget = ", budget %.0f" % causes[0]["sampler_budget_ms_per_s"] if causes and "sampler_budget_ms_per_s" in causes[0] else ""
print("  sampler CPU: %s ms/s%s | late releases explained: %s" % (", ".join("%.1f" % v for v in sampler["sampler_cpu_ms_per_s"]), budget,
      ", ".join("%.1f %% of %d" % (e, n) for e, n in zip(sampler["explained_percent"], sampler["late_releases"]))))
if under_load:
    result["under_load"] = {"load": "stress-ng --cpu 1 --vm 1 --vm-bytes 256M --io 1 --taskset 0"}
    latency_section("-load", ", under load: stress-ng --cpu 1 --vm 1 --io 1 on CPU 0", result["under_load"])
json.dump(result, open(json_out, "w"), indent=2)
print("(the same as JSON: %s)" % json_out)
PY
