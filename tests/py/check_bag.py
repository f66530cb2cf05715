"""Opens a rosbag2 bag written by smoke_seg with two independent readers and decodes every
message: rosbags (AnyReader, ROS 2 Jazzy type store with vision_msgs and the project's types from
the project's .msg files) and the MCAP reference reader with mcap-ros2-support (which decodes with
the schemas stored in the file). Prints one JSON line: per reader, messages decoded by topic, and
the mask sizes and stamps."""
import json
import sys
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from rosbags_types import typestore


def main(bag):
    bag = Path(bag)
    out = {"rosbags": {}, "mcap_ros2": {}, "masks": [], "inputs": [], "metadata_topics": {}}
    ts = typestore()
    with AnyReader([bag], default_typestore=ts) as reader:
        for conn, _t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            out["rosbags"][conn.topic] = out["rosbags"].get(conn.topic, 0) + 1
            if conn.topic.endswith("/mask"):
                out["masks"].append([msg.header.stamp.sec, msg.header.stamp.nanosec, msg.width, msg.height, msg.encoding])
            elif conn.msgtype in ("sensor_msgs/msg/CompressedImage", "sensor_msgs/msg/Image") and "smoke_seg" not in conn.topic:
                out["inputs"].append([msg.header.stamp.sec, msg.header.stamp.nanosec])
        out["metadata_topics"] = {c.topic: c.msgtype for c in reader.connections}
    for f in sorted(bag.glob("*.mcap")):
        with open(f, "rb") as fh:
            r = make_reader(fh, decoder_factories=[DecoderFactory()])
            for schema, channel, message, decoded in r.iter_decoded_messages():
                assert decoded is not None
                out["mcap_ros2"][channel.topic] = out["mcap_ros2"].get(channel.topic, 0) + 1
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
