"""Writes a rosbag2 bag (rosbags' writer, MCAP storage) holding every message of another bag and,
before them, one /tf_static (tf2_msgs/msg/TFMessage) that mounts the camera as a URDF would:
base_link -> camera_link (roll, pitch, yaw in radians, z-y-x as REP-103's rpy, and x, y, z in
metres) -> camera_optical_frame (ROS's optical rotation, rpy -pi/2, 0, -pi/2).

Usage: tf_bag.py SRC DST ROLL PITCH YAW X Y Z
"""
import math
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore


def quaternion(roll, pitch, yaw):
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def main(src, dst, roll, pitch, yaw, x, y, z):
    ts = get_typestore(Stores.ROS2_JAZZY)
    T = ts.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    Vec, Quat = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    Tr, TrS, TF = T["geometry_msgs/msg/Transform"], T["geometry_msgs/msg/TransformStamped"], T["tf2_msgs/msg/TFMessage"]

    def stamped(parent, child, xyz, q, t):
        h = Header(stamp=Time(sec=t // 10**9, nanosec=t % 10**9), frame_id=parent)
        return TrS(header=h, child_frame_id=child,
                   transform=Tr(translation=Vec(x=xyz[0], y=xyz[1], z=xyz[2]), rotation=Quat(x=q[0], y=q[1], z=q[2], w=q[3])))

    with AnyReader([Path(src)], default_typestore=ts) as r:
        messages = [(c.topic, c.msgtype, t, bytes(raw)) for c, t, raw in r.messages()]
    t0 = messages[0][2] - 1
    tf = TF(transforms=[
        stamped("base_link", "camera_link", (x, y, z), quaternion(roll, pitch, yaw), t0),
        stamped("camera_link", "camera_optical_frame", (0.0, 0.0, 0.0), quaternion(-math.pi / 2, 0.0, -math.pi / 2), t0),
    ])
    with Writer(Path(dst), version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}
        static = w.add_connection("/tf_static", "tf2_msgs/msg/TFMessage", typestore=ts)
        w.write(static, t0, bytes(ts.serialize_cdr(tf, "tf2_msgs/msg/TFMessage")))
        for topic, msgtype, t, raw in messages:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msgtype, typestore=ts)
            w.write(conns[topic], t, raw)
    print(len(messages) + 1)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], *map(float, sys.argv[3:9]))
