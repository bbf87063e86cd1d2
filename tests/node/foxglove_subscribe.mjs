// A Foxglove WebSocket viewer, built from the libraries the Foxglove app itself uses: its protocol
// client (@foxglove/ws-protocol) and its ROS 2 schema parser and CDR reader (@foxglove/rosmsg,
// @foxglove/rosmsg2-serialization).
//
//   node foxglove_subscribe.mjs ws://127.0.0.1:8765 /quad0/plant/pose,/quad0/events [--expect-stdin]
//
// Subscribes to the named channels as soon as they are advertised, prints `subscribed`, decodes
// every message, and after the run's `stopped` event (or 60 s) prints one JSON line: the
// advertised channels, per-topic counts, decode errors, whether pose stamps only increased,
// and the last pose. It waits 500 ms after `stopped` for messages still on their way; with
// --expect-stdin it waits instead until the counts of a JSON line on stdin ({topic: count}, from
// the run's report, which a test gives once the run has ended) have come, or 10 s after that line.
// The three are CommonJS packages: import each whole.
import wsProtocol from "@foxglove/ws-protocol";
import rosmsg from "@foxglove/rosmsg";
import rosmsg2 from "@foxglove/rosmsg2-serialization";
import WebSocket from "ws";
import readline from "node:readline";

const { FoxgloveClient } = wsProtocol;
const { parse } = rosmsg;
const { MessageReader } = rosmsg2;

const expectStdin = process.argv.includes("--expect-stdin");
const [url, topicList] = process.argv.slice(2).filter((a) => a !== "--expect-stdin");
const wanted = new Set((topicList ?? "").split(",").filter((t) => t.length > 0));
const client = new FoxgloveClient({ ws: new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]) });

const channels = [];
const bySubscription = new Map();
const counts = {};
let decodeErrors = 0;
let lastPose = null;
let lastImu = null;
let lastStamp = -Infinity;
let stampsIncrease = true;
let stopped = false;
let expected = null;

const stampOf = (header) => header.stamp.sec + header.stamp.nanosec * 1e-9;

// With --expect-stdin: done once `stopped` and every expected count have come.
function finishIfAllCame() {
  if (stopped && expected && Object.entries(expected).every(([topic, n]) => (counts[topic] ?? 0) >= n)) finish();
}

function finish() {
  console.log(JSON.stringify({ channels, counts, decode_errors: decodeErrors, stamps_increase: stampsIncrease, stopped, last_pose: lastPose, last_imu: lastImu }));
  client.close();
  process.exit(0);
}

client.on("advertise", (advertised) => {
  for (const c of advertised) {
    channels.push({ topic: c.topic, encoding: c.encoding, schemaName: c.schemaName, schemaEncoding: c.schemaEncoding });
    if (!wanted.has(c.topic)) continue;
    const reader = new MessageReader(parse(c.schema, { ros2: true }));
    bySubscription.set(client.subscribe(c.id), { topic: c.topic, reader });
    counts[c.topic] = 0;
  }
  if (bySubscription.size === wanted.size) console.log("subscribed");
});

client.on("message", ({ subscriptionId, data }) => {
  const sub = bySubscription.get(subscriptionId);
  if (!sub) return;
  let msg;
  try {
    msg = sub.reader.readMessage(new Uint8Array(data.buffer, data.byteOffset, data.byteLength));
  } catch {
    decodeErrors += 1;
    return;
  }
  counts[sub.topic] += 1;
  if (expectStdin) finishIfAllCame();
  if (sub.topic.endsWith("/sensors/imu")) {
    lastImu = { frame_id: msg.header.frame_id, orientation_covariance: Array.from(msg.orientation_covariance), angular_velocity: msg.angular_velocity, linear_acceleration: msg.linear_acceleration };
  }
  if (sub.topic.endsWith("/plant/pose")) {
    const t = stampOf(msg.header);
    stampsIncrease &&= t > lastStamp;
    lastStamp = t;
    lastPose = { frame_id: msg.header.frame_id, position: msg.pose.position, orientation: msg.pose.orientation };
  }
  if (sub.topic.endsWith("/events") && msg.kind === "stopped") {
    stopped = true;
    if (expectStdin) finishIfAllCame();
    else setTimeout(finish, 500);
  }
});

client.on("error", (e) => {
  console.error(`foxglove_subscribe: ${e.message ?? e}`);
  process.exit(1);
});
if (expectStdin) {
  readline.createInterface({ input: process.stdin }).once("line", (line) => {
    expected = JSON.parse(line);
    setTimeout(finish, 10_000);
    finishIfAllCame();
  });
}
setTimeout(finish, 60_000);
