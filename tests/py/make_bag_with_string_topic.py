"""Writes a rosbag2 bag (rosbags' writer, MCAP storage) with a std_msgs/msg/String topic next to
two CompressedImage frames copied from another bag: input for the unsupported-topic test."""
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore


def main(src, dst):
    ts = get_typestore(Stores.ROS2_JAZZY)
    String = ts.types["std_msgs/msg/String"]
    frames = []
    with AnyReader([Path(src)], default_typestore=ts) as r:
        for conn, t, raw in r.messages():
            frames.append((conn.topic, conn.msgtype, t, bytes(raw)))
            if len(frames) == 2:
                break
    with Writer(Path(dst), version=9, storage_plugin=StoragePlugin.MCAP) as w:
        img = w.add_connection(frames[0][0], frames[0][1], typestore=ts)
        chat = w.add_connection("/chatter", "std_msgs/msg/String", typestore=ts)
        for topic, msgtype, t, raw in frames:
            w.write(img, t, raw)
            w.write(chat, t, ts.serialize_cdr(String(data="hello"), "std_msgs/msg/String"))
    print("ok")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
