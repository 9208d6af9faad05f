"""roslibpy, unchanged, as the robot side of `iom-viz bridge`: publish master poses on a
rosbridge server the bridge is connected to, subscribe to the bridge's outputs there, and
print one JSON summary line. Used by tests/net_bridge.rs.

usage: python roslibpy_bridge.py PORT N MASTER_TOPIC DESIRED_TOPIC MAPPING_TOPIC STALE_MS

Samples go one at a time: the next once this one's desired pose is in, so no queue can
overflow however slowly the machine runs. After the last sample the script waits for the
bridge's held output (the input goes stale after STALE_MS), then three more stale timeouts
to see whether anything else comes. The test driver writes `go` on stdin once the server
holds the bridge's and this script's subscriptions (roslibpy reports neither). Every wait
is bounded and a failure says why on stderr.
"""
import json
import math
import os
import select
import sys
import threading
import time

WAIT_S = 20.0


def fail(why):
    print("roslibpy_bridge: " + why, file=sys.stderr)
    sys.stderr.flush()
    os._exit(1)  # roslibpy's reactor thread would keep a plain exit waiting


import roslibpy

port, n = int(sys.argv[1]), int(sys.argv[2])
master_topic, desired_topic, mapping_topic = sys.argv[3], sys.argv[4], sys.argv[5]
stale_s = float(sys.argv[6]) * 1e-3

ros = roslibpy.Ros(host="127.0.0.1", port=port)
ros.run(timeout=10)

desired, mapping = [], []
arrived = threading.Condition()


def on_desired(msg):
    with arrived:
        desired.append(msg)
        arrived.notify_all()


def on_mapping(msg):
    with arrived:
        mapping.append(msg)
        arrived.notify_all()


def outputs_for(count):
    """Wait (at most WAIT_S) until `count` desired poses and reports have arrived."""
    with arrived:
        return arrived.wait_for(
            lambda: len(desired) >= count and len(mapping) >= count, WAIT_S)


sub = roslibpy.Topic(ros, desired_topic, "geometry_msgs/PoseStamped")
sub.subscribe(on_desired)
sub_map = roslibpy.Topic(ros, mapping_topic, "iom_viz/Mapping")
sub_map.subscribe(on_mapping)
pub = roslibpy.Topic(ros, master_topic, "geometry_msgs/PoseStamped")
pub.advertise()

ready, _, _ = select.select([sys.stdin], [], [], WAIT_S)
if not ready or sys.stdin.readline().strip() != "go":
    fail("no go from the driver within %.0f s" % WAIT_S)

sent = []
for k in range(n):
    # A motion that turns about all three axes, so every method has something to discard.
    a, b = 0.02 * k, 0.013 * k
    q = [math.sin(a) * 0.6, math.sin(a) * 0.8 * math.cos(b), math.sin(a) * 0.8 * math.sin(b),
         math.cos(a)]
    msg = {
        "header": {"seq": k, "stamp": {"secs": 100, "nsecs": 1000000 * k + 7}, "frame_id": "haption"},
        "pose": {
            "position": {"x": 0.01 * k, "y": -0.002 * k, "z": 0.3},
            "orientation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]},
        },
    }
    sent.append(msg)
    pub.publish(roslibpy.Message(msg))
    if not outputs_for(k + 1):
        fail("no output for sample %d within %.0f s (%d desired, %d reports)"
             % (k, WAIT_S, len(desired), len(mapping)))

held = outputs_for(n + 1)
time.sleep(3 * stale_s)
pub.unadvertise()
sub.unsubscribe()
sub_map.unsubscribe()
with arrived:
    print(json.dumps({
        "ok": held,
        "sent": sent,
        "desired": list(desired),
        "mapping": list(mapping),
    }))
sys.stdout.flush()
ros.terminate()
