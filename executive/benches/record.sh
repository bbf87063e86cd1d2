#!/usr/bin/env bash
# The flight recorder's cost, back to back on one machine (docs/benchmarks.md, "The flight
# recorder"): real-time runs without and with --out (release latency, misses), lockstep runs
# without and with it (the tick against the raw round trip), and one real-time run's recorder
# CPU and disk. Usage: executive/benches/record.sh [ROUNDS] [SECONDS], as root, after
# `cargo build`. Debug binaries unless EXECUTIVE says otherwise.
set -euo pipefail
cd "$(dirname "$0")/../.."
EXE=${EXECUTIVE:-target/debug/executive}
ROUNDS=${1:-5}
D=${2:-10}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
field() { python3 -c "import json,sys; r=json.load(sys.stdin); t=r['timing']; print($1)"; }
echo "real time, $D s each: attitude release latency p99 / p99.9 (µs), deadline misses"
for i in $(seq "$ROUNDS"); do
  for mode in none out; do
    args=(run --duration "$D" --json --run "rb-$mode-$i-$$")
    [ "$mode" = out ] && args+=(--out "$out/rt-$i")
    printf '  %-4s ' "$mode"
    "$EXE" "${args[@]}" 2>/dev/null | field "t['attitude']['release_latency_us']['p99'], t['attitude']['release_latency_us']['p999'], t['attitude']['deadline_misses'], t['record_batches_lost']"
  done
done
echo "lockstep, $D s each: tick (µs), raw round trip p50 (µs), their ratio"
for i in $(seq "$ROUNDS"); do
  for mode in none out; do
    args=(run --mode lockstep --duration "$D" --json --run "lb-$mode-$i-$$")
    [ "$mode" = out ] && args+=(--out "$out/ls-$i")
    printf '  %-4s ' "$mode"
    "$EXE" "${args[@]}" 2>/dev/null | field "round(t['lockstep_tick_us'], 1), t['round_trip_us']['p50'], round(t['lockstep_tick_vs_round_trip'], 1)"
  done
done
echo "one real-time run of 60 s with --out: the recorder's CPU and the record's size"
name="rc-$$"
"$EXE" run --duration 60 --json --run "$name" --out "$out/rc" > "$out/rc.json" 2>/dev/null &
run=$!
cpu=0; largest=0
while kill -0 "$run" 2>/dev/null; do
  if p=$(pgrep -f "flight-recorder --run $name" | head -1); then
    cpu=$(awk '{print $14 + $15}' "/proc/$p/stat" 2>/dev/null || echo "$cpu")
    size=$(du -sb "$out/rc/record" 2>/dev/null | cut -f1 || echo 0)
    [ "${size:-0}" -gt "$largest" ] && largest=$size
  fi
  sleep 0.2
done
echo "  recorder CPU $(python3 -c "print(round($cpu / $(getconf CLK_TCK), 2))") s; record/ at its largest $largest B; timing-script.bin $(stat -c %s "$out/rc/timing-script.bin") B, trace.csv $(stat -c %s "$out/rc/trace.csv") B"
