"""roslibpy, unchanged, against `iom-viz serve`: publish master poses, subscribe to the
node's outputs, print one JSON summary line. Used by tests/net_roslibpy.rs.

usage: python roslibpy_check.py PORT N [SECRET]

With SECRET the client first authenticates with rosauth's MAC scheme through roslibpy's
own `Ros.authenticate` (the MAC computed here with hashlib, as a trusted source would).

roslibpy does not report when the node has taken a subscription (rosbridge sends no
acknowledgement, and roslibpy ignores `status` frames), so the test driver watches the
node's per-client stats and writes a line on stdin when they have landed: `go` after
both subscriptions, `go` again after both unsubscriptions. Each wait here is bounded and
fails with a message on stderr.
"""
import hashlib
import json
import math
import os
import select
import sys
import threading
import time

WAIT_S = 20.0


def fail(why):
    print("roslibpy_check: " + why, file=sys.stderr)
    sys.stderr.flush()
    os._exit(1)  # roslibpy's reactor thread would keep a plain exit waiting


def wait_for_driver(what):
    """Block until the driver writes a line on stdin (at most WAIT_S)."""
    ready, _, _ = select.select([sys.stdin], [], [], WAIT_S)
    if not ready or sys.stdin.readline().strip() != "go":
        fail("no go from the driver within %.0f s (%s)" % (WAIT_S, what))

import roslibpy

port, n = int(sys.argv[1]), int(sys.argv[2])
ros = roslibpy.Ros(host="127.0.0.1", port=port)
if len(sys.argv) > 3:
    secret = sys.argv[3]
    client, dest, rand, level = "127.0.0.1", "127.0.0.1", "xyzzy-%d" % time.time_ns(), "admin"
    t = int(time.time())
    end = t + 3600
    mac = hashlib.sha512(
        (secret + client + dest + rand + str(t) + level + str(end)).encode()
    ).hexdigest()
    ros.authenticate(mac, client, dest, rand, t, level, end)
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
    """Wait (at most WAIT_S) until the outputs of `count` samples have arrived."""
    with arrived:
        return arrived.wait_for(
            lambda: len(desired) >= count and len(mapping) >= count, WAIT_S)


sub = roslibpy.Topic(ros, "/iom/slave_pose_desired", "geometry_msgs/PoseStamped")
sub.subscribe(on_desired)
sub_map = roslibpy.Topic(ros, "/iom/mapping", "iom_viz/Mapping")
sub_map.subscribe(on_mapping)
wait_for_driver("subscriptions")

pub = roslibpy.Topic(ros, "/iom/master_pose", "geometry_msgs/PoseStamped")
ok = True
for k in range(n):
    a = 0.01 * k
    pub.publish(roslibpy.Message({
        "header": {"seq": k, "stamp": {"secs": 100 + k, "nsecs": k}, "frame_id": "master"},
        "pose": {
            "position": {"x": a, "y": 0.0, "z": 0.0},
            # a rotation of 2a about y (x, y, z, w)
            "orientation": {"x": 0.0, "y": math.sin(a), "z": 0.0, "w": math.cos(a)},
        },
    }))
    # One sample in flight at a time: the next is sent once this one's outputs are in, so
    # no queue anywhere can overflow, however slowly the machine runs.
    if not outputs_for(k + 1):
        print("roslibpy_check: no outputs for sample %d within %.0f s" % (k, WAIT_S),
              file=sys.stderr)
        ok = False
        break

pub.unadvertise()
sub.unsubscribe()
sub_map.unsubscribe()
wait_for_driver("unsubscriptions")
print(json.dumps({
    "ok": ok,
    "desired": desired,
    "mapping": mapping,
}))
sys.stdout.flush()
ros.terminate()
