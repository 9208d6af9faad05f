"""Writes ROS 2 bags with independent writers for tests/recording_ros2.rs.

Usage: ros2_bags.py OUTDIR

Writes, from one deterministic message list (a master pose trajectory on three pose types,
joint states, and a std_msgs/msg/String topic that the reader must skip):

- OUTDIR/bag_mcap/    rosbags' rosbag2 writer, version 8, MCAP storage
- OUTDIR/bag_db3/     the same with sqlite3 storage (.db3)
- OUTDIR/ros2.mcap    mcap-ros2-support's writer (its own CDR encoder; zstd chunks, small
                      chunk size so that there are several)
- OUTDIR/ros2_lz4.mcap  the same writer with lz4 chunks (the LZ4 frame format of the PyPI
                      `lz4`), without the TransformStamped and covariance topics: one pose
                      topic, as the app opens a bag
- OUTDIR/bag_split/   two rosbags MCAP files split by time, with a metadata.yaml that lists
                      both (rosbags' own metadata of the first, with the file list and the
                      counts of both)
- OUTDIR/ambiguous.mcap  one topic on two channels of different types (mcap's writer)

and prints the expected values as JSON on stdout: every message with its topic, type, log
time, header stamp and values (floats as the u64 bit patterns of their IEEE 754 doubles, so
that the comparison is exact and no decimal parser is involved), plus big-endian CDR
encodings (rosbags, little_endian=False) of one message of each type.
"""

import json
import math
import shutil
import struct
import sys
from pathlib import Path

from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_ros2.writer import Writer as Ros2McapWriter
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from ruamel.yaml import YAML

TS = get_typestore(Stores.ROS2_HUMBLE)

POSE = "geometry_msgs/msg/PoseStamped"
TF = "geometry_msgs/msg/TransformStamped"
COV = "geometry_msgs/msg/PoseWithCovarianceStamped"
JOINTS = "sensor_msgs/msg/JointState"
STRING = "std_msgs/msg/String"

TOPICS = [
    ("/master/pose", POSE),
    ("/master/tf", TF),
    ("/master/pose_cov", COV),
    ("/slave/joint_states", JOINTS),
    ("/chatter", STRING),
]

JOINT_NAMES = ["shoulder_pan", "shoulder_lift", "elbow", "wrist_roll_joint_with_a_long_name"]


def bits(x):
    return struct.unpack("<Q", struct.pack("<d", x))[0]


def unit_quat(i):
    # A smooth but irregular rotation; normalised in double precision, so the recorded
    # components are not short decimals.
    w, x, y, z = math.cos(0.3 * i) + 1.5, math.sin(0.7 * i), 0.1 * i - 0.4, math.cos(1.3 * i)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return [w / n, x / n, y / n, z / n]


def message_list():
    """The messages in log-time order: (topic, type, log_time_ns, fields)."""
    out = []
    log = 1_700_000_500_000_000_000
    # Uneven spacing: 1 ms, 7 ms, 2.5 ms, ... with a 40 ms gap in the middle.
    gaps = [1_000_000, 7_000_000, 2_500_000, 13_000, 40_000_000, 3_300_001]
    pose_topics = [t for t in TOPICS if t[1] in (POSE, TF, COV)]
    for i in range(24):
        log += gaps[i % len(gaps)] + 17 * i
        topic, typ = pose_topics[i % 3] if i % 4 != 3 else ("/slave/joint_states", JOINTS)
        if i % 7 == 5:
            topic, typ = "/chatter", STRING
        # Header stamps: the sender's clock, behind the log time by an uneven latency,
        # one of them before the epoch (negative sec) and one zero.
        if i == 9:
            sec, nsec = -2, 250_000_001
        elif i == 10:
            sec, nsec = 0, 0
        else:
            stamp = log - 1_234_567 - 1_000 * i * i
            sec, nsec = divmod(stamp, 1_000_000_000)
        p = [0.1 * i + math.sin(i), -0.37 * i + 1e-9 * i * i, math.pi / (i + 1)]
        q = unit_quat(i)
        fields = {
            "sec": sec,
            "nsec": nsec,
            "frame": "master_base" if i % 2 else "",
            "p": p,
            "q": q,
            "child": "stylus_tip" * (i % 3),
            "cov": [0.001 * (k + 1) * (i + 1) for k in range(36)],
            "names": JOINT_NAMES[: 2 + i % 3],
            "position": [math.sin(0.2 * i + k) for k in range(2 + i % 3)],
            "velocity": [] if i % 2 else [0.5 * k for k in range(2 + i % 3)],
            "effort": [],
            "text": "hello " * (i % 4),
        }
        out.append((topic, typ, log, fields))
    return out


def rosbags_msg(typ, f):
    m = TS.types
    stamp = m["builtin_interfaces/msg/Time"](sec=f["sec"], nanosec=f["nsec"])
    header = m["std_msgs/msg/Header"](stamp=stamp, frame_id=f["frame"])
    p, q = f["p"], f["q"]
    point = m["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2])
    quat = m["geometry_msgs/msg/Quaternion"](x=q[1], y=q[2], z=q[3], w=q[0])
    pose = m["geometry_msgs/msg/Pose"](position=point, orientation=quat)
    if typ == POSE:
        return m[POSE](header=header, pose=pose)
    if typ == TF:
        tr = m["geometry_msgs/msg/Vector3"](x=p[0], y=p[1], z=p[2])
        t = m["geometry_msgs/msg/Transform"](translation=tr, rotation=quat)
        return m[TF](header=header, child_frame_id=f["child"], transform=t)
    if typ == COV:
        import numpy as np

        pwc = m["geometry_msgs/msg/PoseWithCovariance"](
            pose=pose, covariance=np.array(f["cov"], dtype=np.float64)
        )
        return m[COV](header=header, pose=pwc)
    if typ == JOINTS:
        import numpy as np

        return m[JOINTS](
            header=header,
            name=list(f["names"]),
            position=np.array(f["position"], dtype=np.float64),
            velocity=np.array(f["velocity"], dtype=np.float64),
            effort=np.array(f["effort"], dtype=np.float64),
        )
    return m[STRING](data=f["text"])


def dict_msg(typ, f):
    """The same message as nested dicts, for mcap-ros2-support's encoder."""
    header = {"stamp": {"sec": f["sec"], "nanosec": f["nsec"]}, "frame_id": f["frame"]}
    p, q = f["p"], f["q"]
    point = {"x": p[0], "y": p[1], "z": p[2]}
    quat = {"x": q[1], "y": q[2], "z": q[3], "w": q[0]}
    pose = {"position": point, "orientation": quat}
    if typ == POSE:
        return {"header": header, "pose": pose}
    if typ == TF:
        return {
            "header": header,
            "child_frame_id": f["child"],
            "transform": {"translation": point, "rotation": quat},
        }
    if typ == COV:
        return {"header": header, "pose": {"pose": pose, "covariance": f["cov"]}}
    if typ == JOINTS:
        return {
            "header": header,
            "name": f["names"],
            "position": f["position"],
            "velocity": f["velocity"],
            "effort": f["effort"],
        }
    return {"data": f["text"]}


def write_rosbags(path, plugin, msgs):
    with Writer(path, version=8, storage_plugin=plugin) as w:
        conns = {}
        for topic, typ in TOPICS:
            conns[topic] = w.add_connection(topic, typ, typestore=TS)
        for topic, typ, log, f in msgs:
            w.write(conns[topic], log, TS.serialize_cdr(rosbags_msg(typ, f), typ))


def write_split(out, msgs):
    half = len(msgs) // 2
    parts = [out / "split_a", out / "split_b"]
    for part, chunk in zip(parts, [msgs[:half], msgs[half:]]):
        write_rosbags(part, StoragePlugin.MCAP, chunk)
    bag = out / "bag_split"
    bag.mkdir()
    yaml = YAML()
    meta_a = yaml.load((parts[0] / "metadata.yaml").read_text())
    meta_b = yaml.load((parts[1] / "metadata.yaml").read_text())
    names = []
    for k, part in enumerate(parts):
        src = next(part.glob("*.mcap"))
        name = f"bag_split_{k}.mcap"
        shutil.copy(src, bag / name)
        names.append(name)
    info = meta_a["rosbag2_bagfile_information"]
    info_b = meta_b["rosbag2_bagfile_information"]
    info["relative_file_paths"] = names
    info["message_count"] = len(msgs)
    start_b = info_b["starting_time"]["nanoseconds_since_epoch"]
    end = start_b + info_b["duration"]["nanoseconds"]
    info["duration"]["nanoseconds"] = end - info["starting_time"]["nanoseconds_since_epoch"]
    for ta, tb in zip(info["topics_with_message_count"], info_b["topics_with_message_count"]):
        ta["message_count"] += tb["message_count"]
    info["files"] = [
        {
            "path": name,
            "starting_time": fi["starting_time"],
            "duration": fi["duration"],
            "message_count": fi["message_count"],
        }
        for name, fi in zip(names, info["files"] + info_b["files"])
    ]
    with open(bag / "metadata.yaml", "w") as fh:
        yaml.dump(meta_a, fh)
    for part in parts:
        shutil.rmtree(part)


def write_mcap_ros2(path, msgs, compression=CompressionType.ZSTD):
    with open(path, "wb") as fh:
        w = Ros2McapWriter(fh, chunk_size=600, compression=compression)
        schemas = {
            typ: w.register_msgdef(typ, TS.generate_msgdef(typ, ros_version=2)[0])
            for _, typ in TOPICS
        }
        for seq, (topic, typ, log, f) in enumerate(msgs):
            w.write_message(topic, schemas[typ], dict_msg(typ, f), log_time=log,
                            publish_time=log + 5, sequence=seq)
        w.finish()


def write_ambiguous(path, msgs):
    """/master/pose as PoseStamped on one channel and as JointState on another."""
    with open(path, "wb") as fh:
        w = McapWriter(fh, compression=CompressionType.NONE)
        w.start(profile="ros2", library="ros2_bags.py")
        chans = {}
        for typ in (POSE, JOINTS):
            sid = w.register_schema(typ, "ros2msg", TS.generate_msgdef(typ, ros_version=2)[0].encode())
            chans[typ] = w.register_channel("/master/pose", "cdr", sid)
        for topic, typ, log, f in msgs:
            if typ in chans:
                data = bytes(TS.serialize_cdr(rosbags_msg(typ, f), typ))
                w.add_message(chans[typ], log_time=log, data=data, publish_time=log)
        w.finish()


def expected(msgs):
    rows = []
    for topic, typ, log, f in msgs:
        row = {"topic": topic, "type": typ, "log_time": log}
        if typ != STRING:
            row["stamp_ns"] = f["sec"] * 1_000_000_000 + f["nsec"]
        if typ in (POSE, TF, COV):
            row["p"] = [bits(x) for x in f["p"]]
            row["r_wxyz"] = [bits(x) for x in f["q"]]
        if typ == JOINTS:
            row["name"] = f["names"]
            row["position"] = [bits(x) for x in f["position"]]
        rows.append(row)
    return rows


def main():
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    msgs = message_list()
    write_rosbags(out / "bag_mcap", StoragePlugin.MCAP, msgs)
    write_rosbags(out / "bag_db3", StoragePlugin.SQLITE3, msgs)
    write_mcap_ros2(out / "ros2.mcap", msgs)
    one_pose = [m for m in msgs if m[1] not in (TF, COV)]
    write_mcap_ros2(out / "ros2_lz4.mcap", one_pose, CompressionType.LZ4)
    write_split(out, msgs)
    write_ambiguous(out / "ambiguous.mcap", msgs)
    big_endian = []
    seen = set()
    for k, (topic, typ, log, f) in enumerate(msgs):
        if typ not in seen:
            seen.add(typ)
            data = bytes(TS.serialize_cdr(rosbags_msg(typ, f), typ, little_endian=False))
            big_endian.append({"index": k, "type": typ, "hex": data.hex()})
    counts = {t: sum(1 for m in msgs if m[0] == t) for t, _ in TOPICS}
    json.dump(
        {
            "topics": [{"name": t, "type": ty, "count": counts[t]} for t, ty in TOPICS],
            "messages": expected(msgs),
            "big_endian": big_endian,
        },
        sys.stdout,
    )


if __name__ == "__main__":
    main()
