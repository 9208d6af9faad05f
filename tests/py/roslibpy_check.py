"""roslibpy, unchanged, against `iom-viz serve`: publish master poses, subscribe to the
node's outputs, print one JSON summary line. Used by tests/net_roslibpy.rs.

usage: python roslibpy_check.py PORT N [SECRET]

With SECRET the client first authenticates with rosauth's MAC scheme through roslibpy's
own `Ros.authenticate` (the MAC computed here with hashlib, as a trusted source would).
"""
import hashlib
import json
import sys
import threading
import time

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
done = threading.Event()


def on_desired(msg):
    desired.append(msg)
    if len(desired) >= n and len(mapping) >= n:
        done.set()


def on_mapping(msg):
    mapping.append(msg)
    if len(desired) >= n and len(mapping) >= n:
        done.set()


sub = roslibpy.Topic(ros, "/iom/slave_pose_desired", "geometry_msgs/PoseStamped")
sub.subscribe(on_desired)
sub_map = roslibpy.Topic(ros, "/iom/mapping", "iom_viz/Mapping")
sub_map.subscribe(on_mapping)
time.sleep(0.5)  # let the subscriptions land before the first sample

pub = roslibpy.Topic(ros, "/iom/master_pose", "geometry_msgs/PoseStamped")
for k in range(n):
    a = 0.01 * k
    pub.publish(roslibpy.Message({
        "header": {"seq": k, "stamp": {"secs": 100 + k, "nsecs": k}, "frame_id": "master"},
        "pose": {
            "position": {"x": a, "y": 0.0, "z": 0.0},
            # a rotation of 2a about y (x, y, z, w)
            "orientation": {"x": 0.0, "y": __import__("math").sin(a), "z": 0.0,
                            "w": __import__("math").cos(a)},
        },
    }))
    time.sleep(0.005)

ok = done.wait(20)
pub.unadvertise()
sub.unsubscribe()
sub_map.unsubscribe()
time.sleep(0.2)
print(json.dumps({
    "ok": ok,
    "desired": desired,
    "mapping": mapping,
}))
sys.stdout.flush()
ros.terminate()
