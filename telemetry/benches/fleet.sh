#!/usr/bin/env bash
# Benches on a Zenoh router, measured (root: network namespaces; the tests' Python environment).
# A lab of network namespaces as tests/fleet.rs builds it: a router (the official Python client
# in router mode), four bench hosts and a station, on a bridge of their own (10.214.0.0/24),
# removed at the end whatever happens. Then:
#   1. latency: one real-time bench (`executive run --telemetry` as a client of the router) and,
#      beside it on the same host in the same seconds, raw Zenoh puts at 1 kHz; at the station,
#      each plant pose and each raw put is timed from its system-time stamp to its receipt, so
#      the bridge's share is the difference;
#   2. delivery: 1, 2 and 4 benches at once, poses received at the station per vehicle against
#      what each bridge published.
# Builds the workspace's dev profile (dependencies optimised; a release build of zenoh takes
# about 11 minutes here). Prints a table and writes JSON (FLEET_JSON, default target/fleet.json).
# Usage: telemetry/benches/fleet.sh [seconds per run, default 10]
set -euo pipefail
cd "$(dirname "$0")/../.."
secs=${1:-10}
json_out=${FLEET_JSON:-target/fleet.json}
[ "$(id -u)" = 0 ] || { echo "fleet.sh: needs root (network namespaces, SCHED_FIFO)" >&2; exit 2; }
cargo build --workspace --quiet
cargo build -p telemetry --example fleet_probe --quiet
py=target/test-env/python/bin/python
[ -x "$py" ] || { echo "fleet.sh: $py missing: run the tests once (cargo test -p system-tests --test fleet provisions it)" >&2; exit 2; }
bin=target/debug
probe=target/debug/examples/fleet_probe
tag=qxb
hosts=(router bench0 bench1 bench2 bench3 station)
out=
cleanup() {
  for h in "${hosts[@]}" switch; do
    for p in $(ip netns pids "$tag-$h" 2> /dev/null); do kill -9 "$p" 2> /dev/null || true; done
    ip netns del "$tag-$h" 2> /dev/null || true
  done
  [ -z "$out" ] || rm -rf "$out"
}
trap cleanup EXIT
cleanup
out=$(mktemp -d)
ip netns add $tag-switch
ip -n $tag-switch link add br0 type bridge
ip -n $tag-switch link set br0 up
for i in "${!hosts[@]}"; do
  h=${hosts[$i]}
  ip netns add "$tag-$h"
  ip link add name "${tag}h$i" netns "$tag-$h" type veth peer name "${tag}s$i" netns $tag-switch
  ip -n $tag-switch link set "${tag}s$i" master br0 up
  ip -n "$tag-$h" addr add "10.214.0.$((i + 1))/24" dev "${tag}h$i"
  ip -n "$tag-$h" link set "${tag}h$i" up
  ip -n "$tag-$h" link set lo up
done
router=tcp/10.214.0.1:7447
in_ns() { local h=$1; shift; ip netns exec "$tag-$h" "$@"; }
in_ns router "$py" tests/python/router.py $router > "$out/router.txt" &
for _ in $(seq 50); do grep -q ready "$out/router.txt" 2> /dev/null && break; sleep 0.1; done
printf '[failsafe]\nenabled = false\n' > "$out/config.toml"
client=(-m client -e $router)
bench() { # host vehicle report
  in_ns "$1" $bin/executive run --duration "$secs" --json --run "fleetbench-$2" --config "$out/config.toml" \
    --telemetry "${client[@]}" --namespace "$2" --telemetry-wait-peers 1 > "$3" 2> /dev/null
}
wait_ready() { for _ in $(seq 100); do grep -q "probe: ready" "$1" 2> /dev/null && return; sleep 0.05; done; }

echo "== latency, ${secs} s: a real-time bench beside raw Zenoh puts, both timed at the station"
# (The router runs to the end: each step waits for its own processes only.)
in_ns station $probe sub --key '0/quad0/plant/pose/**' --seconds $((secs + 8)) "${client[@]}" > "$out/sub-bridge.txt" &
subs=($!)
in_ns station $probe sub --key 'lab/raw' --raw --seconds $((secs + 8)) "${client[@]}" > "$out/sub-raw.txt" &
subs+=($!)
wait_ready "$out/sub-bridge.txt"
wait_ready "$out/sub-raw.txt"
bench bench0 quad0 "$out/latency-run.json" &
run=$!
sleep 3
in_ns bench0 $probe pub --key lab/raw --seconds $((secs - 4)) "${client[@]}" > /dev/null
wait $run "${subs[@]}"
for n in 1 2 4; do
  echo "== delivery: $n bench(es) at once, ${secs} s"
  in_ns station $probe sub --key '0/*/plant/pose/**' --seconds $((secs + 8)) "${client[@]}" > "$out/sub-$n.txt" &
  pids=($!)
  wait_ready "$out/sub-$n.txt"
  for v in $(seq 0 $((n - 1))); do
    bench "bench$v" "quad$v" "$out/run-$n-$v.json" &
    pids+=($!)
  done
  wait "${pids[@]}"
done

python3 - "$out" "$secs" "$json_out" <<'PY'
import json, os, sys
out, secs, json_out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
def last_json(name):
    lines = [l for l in open(os.path.join(out, name)) if l.startswith("{")]
    return json.loads(lines[-1])
result = {"seconds": secs}
b, r = last_json("sub-bridge.txt").get("quad0", {}), last_json("sub-raw.txt").get("raw", {})
run = json.load(open(os.path.join(out, "latency-run.json")))
row = "  %-44s %8s %8s %9s %9s"
fmt = lambda v: "%.1f" % v if v is not None else "-"
print(row % ("", "p50 µs", "p99 µs", "received", "sent"))
print(row % ("plant state -> bridge -> router -> station", fmt(b.get("latency_us", {}).get("p50")), fmt(b.get("latency_us", {}).get("p99")),
             b.get("received"), run["telemetry"]["bridge"]["published"]["plant/pose"]))
print(row % ("raw Zenoh put -> router -> station", fmt(r.get("latency_us", {}).get("p50")), fmt(r.get("latency_us", {}).get("p99")),
             r.get("received"), (secs - 4) * 1000))
added = {k: b["latency_us"][k] - r["latency_us"][k] for k in ("p50", "p99")} if b and r else None
if added:
    print("  the bridge adds p50 %.1f µs, p99 %.1f µs (target: p50 <= 50 µs)" % (added["p50"], added["p99"]))
print("  the bench's attitude p99 meanwhile: %.1f µs" % run["timing"]["attitude"]["release_latency_us"]["p99"])
result["latency"] = {"bridge_path_us": b.get("latency_us"), "raw_zenoh_us": r.get("latency_us"), "bridge_added_us": added}
result["delivery"] = {}
for n in (1, 2, 4):
    seen = last_json("sub-%d.txt" % n)
    per = []
    for v in range(n):
        rep = json.load(open(os.path.join(out, "run-%d-%d.json" % (n, v))))
        published = rep["telemetry"]["bridge"]["published"]["plant/pose"]
        got = seen.get("quad%d" % v, {}).get("received", 0)
        per.append({"vehicle": "quad%d" % v, "published": published, "received": got, "ratio": got / published if published else None,
                    "gaps": seen.get("quad%d" % v, {}).get("gaps"), "attitude_p99_us": rep["timing"]["attitude"]["release_latency_us"]["p99"]})
    result["delivery"][str(n)] = per
    print("  %d vehicle(s): %s" % (n, ", ".join("%s %d/%d (%.2f %%), attitude p99 %.0f µs"
          % (p["vehicle"], p["received"], p["published"], 100 * (p["ratio"] or 0), p["attitude_p99_us"]) for p in per)))
json.dump(result, open(json_out, "w"), indent=2)
print("(the same as JSON: %s)" % json_out)
PY
