"""roslibpy, unchanged, as a second master against `iom-viz serve`: another client owns
the master input, so every sample this one publishes is refused (one master at a time).
Used by tests/net_roslibpy.rs.

usage: python roslibpy_refused.py PORT N

roslibpy ignores `status` frames, so the refusals are checked by the test driver, in the
node's stats; it writes `go` on stdin once it has seen all N refused, and the script then
ends. Each wait here is bounded and fails with a message on stderr.
"""
import math
import os
import select
import sys

WAIT_S = 20.0


def fail(why):
    print("roslibpy_refused: " + why, file=sys.stderr)
    sys.stderr.flush()
    os._exit(1)  # roslibpy's reactor thread would keep a plain exit waiting


import roslibpy

port, n = int(sys.argv[1]), int(sys.argv[2])
ros = roslibpy.Ros(host="127.0.0.1", port=port)
ros.run(timeout=10)
pub = roslibpy.Topic(ros, "/iom/master_pose", "geometry_msgs/PoseStamped")
for k in range(n):
    a = 0.3 + 0.01 * k
    pub.publish(roslibpy.Message({
        "header": {"seq": 1000 + k, "stamp": {"secs": 500 + k, "nsecs": 0}, "frame_id": "stray"},
        "pose": {
            "position": {"x": 1.0, "y": 2.0, "z": 3.0},
            "orientation": {"x": math.sin(a), "y": 0.0, "z": 0.0, "w": math.cos(a)},
        },
    }))
ready, _, _ = select.select([sys.stdin], [], [], WAIT_S)
if not ready or sys.stdin.readline().strip() != "go":
    fail("no go from the driver within %.0f s" % WAIT_S)
print('{"ok": true}')
sys.stdout.flush()
ros.terminate()
