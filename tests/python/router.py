"""A Zenoh router: the official Python client (eclipse-zenoh, the Rust zenoh's version) opened in
router mode, for tests of several benches on one router.

Usage: router.py LISTEN_ENDPOINT. Multicast scouting off (it would send UDP out of the machine).
Prints `router: ready` once listening, then routes until SIGTERM or SIGINT.
"""
import json
import signal
import sys
import threading

import zenoh

stop = threading.Event()
for s in (signal.SIGTERM, signal.SIGINT):
    signal.signal(s, lambda *_: stop.set())

conf = zenoh.Config()
conf.insert_json5("mode", '"router"')
conf.insert_json5("scouting/multicast/enabled", "false")
conf.insert_json5("listen/endpoints", json.dumps([sys.argv[1]]))
conf.insert_json5("transport/shared_memory/enabled", "false")
session = zenoh.open(conf)
print("router: ready", flush=True)
stop.wait()
session.close()
