"""Subscribe to a run's plant poses over Zenoh and decode them from CDR by hand.

Usage: subscribe_pose.py ENDPOINT [NAMESPACE] [--expect-stdin]. Prints one JSON line once the
run's `stopped` event arrives (or after 60 s): how many poses, whether their sequence numbers were
contiguous, and the last decoded pose. With --expect-stdin it then reads a line with the count of
poses the bridge published (a test gives it from the run's report) and takes poses until that many
came (or 10 s), rather than 0.3 s more of any that may still be arriving.
"""
import json
import select
import struct
import sys
import time

import zenoh

expect_stdin = "--expect-stdin" in sys.argv[1:]
args = [a for a in sys.argv[1:] if a != "--expect-stdin"]
endpoint = args[0]
namespace = args[1] if len(args) > 1 else "quad0"

conf = zenoh.Config()
conf.insert_json5("mode", '"peer"')
conf.insert_json5("scouting/multicast/enabled", "false")
conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
session = zenoh.open(conf)
poses = session.declare_subscriber(f"0/{namespace}/plant/pose/**")
events = session.declare_subscriber(f"0/{namespace}/events/**")
print("subscribed", flush=True)


def pose_of(cdr: bytes):
    """geometry_msgs/msg/PoseStamped: header (int32 sec, uint32 nanosec, string frame_id), then
    7 float64 aligned to 8 after the 4-byte encapsulation header."""
    assert cdr[:4] == b"\x00\x01\x00\x00", "little-endian CDR"
    sec, nanosec, n = struct.unpack_from("<iII", cdr, 4)
    frame = cdr[16:16 + n - 1].decode()
    offset = 16 + n
    offset += (8 - (offset - 4) % 8) % 8
    values = struct.unpack_from("<7d", cdr, offset)
    return {"stamp": sec + nanosec * 1e-9, "frame_id": frame, "position": values[:3], "orientation": values[3:]}


def seq_of(attachment: bytes):
    """rmw_zenoh attachment: length-prefixed key, int64, ... ("sequence_number" first)."""
    n = attachment[0]
    assert attachment[1:1 + n] == b"sequence_number"
    return struct.unpack_from("<q", attachment, 1 + n)[0]


count, seqs, last, stopped = 0, [], None, False


def drain():
    """Takes every pose queued so far."""
    global count, last
    sample = poses.try_recv()
    while sample is not None:
        last = pose_of(sample.payload.to_bytes())
        seqs.append(seq_of(sample.attachment.to_bytes()))
        count += 1
        sample = poses.try_recv()


deadline = time.time() + 60
while time.time() < deadline and not stopped:
    drain()
    event = events.try_recv()
    while event is not None:
        stopped |= b"stopped" in event.payload.to_bytes()
        event = events.try_recv()
    if not stopped:
        time.sleep(0.002)
if expect_stdin:
    # Samples published just before the stop event may still be arriving: take them until the
    # count the test gives (once the run has ended) has come, or 10 s after it gave it.
    expected, deadline = None, time.time() + 60
    while time.time() < deadline:
        drain()
        if expected is None:
            if select.select([sys.stdin], [], [], 0.002)[0]:
                line = sys.stdin.readline()
                if not line:
                    break
                expected, deadline = int(line), time.time() + 10
        elif count >= expected:
            break
        else:
            time.sleep(0.002)
else:
    # Samples published just before the stop event may still be arriving.
    time.sleep(0.3)
    drain()
contiguous = seqs == list(range(seqs[0], seqs[0] + len(seqs))) if seqs else False
print(json.dumps({"poses": count, "contiguous": contiguous, "first_seq": seqs[0] if seqs else None, "stopped": stopped, "last": last}))
session.close()
