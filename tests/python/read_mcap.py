"""Decode a recording with the Python MCAP readers: `read_mcap.py FILE.mcap` prints one JSON line
with the message count per topic, the first and last log time per topic (ns), the schema
encoding, and one decoded pose."""
import json
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

counts, times, encodings, pose = {}, {}, set(), None
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    for schema, channel, message, decoded in reader.iter_decoded_messages():
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
        first, last = times.get(channel.topic, (message.log_time, message.log_time))
        times[channel.topic] = (min(first, message.log_time), max(last, message.log_time))
        encodings.add((schema.encoding, channel.message_encoding))
        if channel.topic.endswith("/plant/pose"):
            p = decoded.pose.position
            pose = {"frame_id": decoded.header.frame_id, "position": [p.x, p.y, p.z]}
print(json.dumps({"counts": counts, "times": times, "encodings": sorted(encodings), "pose": pose}))
