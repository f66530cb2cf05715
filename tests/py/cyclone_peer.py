"""A Cyclone DDS peer (the other Tier-1 middleware) for the node, with the ROS 2 types declared
as IDL structs: publishes the frames of a recorded bag one at a time and subscribes to every
output the node sends for them (mask, detections, smoke detections, alert). Each received
sample is re-serialised by Cyclone and decoded with the rosbags Jazzy type store (vision_msgs and
the project's messages registered from the project's .msg files), so both peers' decoders agree.

Run inside a private network namespace: `unshare -n python cyclone_peer.py ...`.
"""
import argparse
import json
import time
from dataclasses import dataclass

from peers import bag_messages, setup_loopback, start_node, stop_node


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--node", required=True)
    ap.add_argument("--node-args", default="")
    ap.add_argument("--bag", required=True)
    ap.add_argument("--max-frames", type=int, default=8)
    ap.add_argument("--log", required=True)
    a = ap.parse_args()
    setup_loopback()

    from cyclonedds.core import Qos, Policy
    from cyclonedds.util import duration
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import array, float32, float64, int32, sequence, uint8, uint16, uint32
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from rosbags.typesys import Stores, get_typestore

    from rosbags_types import to_json, typestore

    @dataclass
    class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
        sec: int32
        nanosec: uint32

    @dataclass
    class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
        stamp: Time
        frame_id: str

    @dataclass
    class Image(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
        header: Header
        height: uint32
        width: uint32
        encoding: str
        is_bigendian: uint8
        step: uint32
        data: sequence[uint8]

    @dataclass
    class RegionOfInterest(IdlStruct, typename="sensor_msgs::msg::dds_::RegionOfInterest_"):
        x_offset: uint32
        y_offset: uint32
        height: uint32
        width: uint32
        do_rectify: bool

    @dataclass
    class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
        x: float64
        y: float64
        z: float64

    @dataclass
    class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
        x: float64
        y: float64
        z: float64
        w: float64

    @dataclass
    class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
        position: Point
        orientation: Quaternion

    @dataclass
    class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
        pose: Pose
        covariance: array[float64, 36]

    @dataclass
    class ObjectHypothesis(IdlStruct, typename="vision_msgs::msg::dds_::ObjectHypothesis_"):
        class_id: str
        score: float64

    @dataclass
    class ObjectHypothesisWithPose(IdlStruct, typename="vision_msgs::msg::dds_::ObjectHypothesisWithPose_"):
        hypothesis: ObjectHypothesis
        pose: PoseWithCovariance

    @dataclass
    class Point2D(IdlStruct, typename="vision_msgs::msg::dds_::Point2D_"):
        x: float64
        y: float64

    @dataclass
    class Pose2D(IdlStruct, typename="vision_msgs::msg::dds_::Pose2D_"):
        position: Point2D
        theta: float64

    @dataclass
    class BoundingBox2D(IdlStruct, typename="vision_msgs::msg::dds_::BoundingBox2D_"):
        center: Pose2D
        size_x: float64
        size_y: float64

    @dataclass
    class Detection2D(IdlStruct, typename="vision_msgs::msg::dds_::Detection2D_"):
        header: Header
        results: sequence[ObjectHypothesisWithPose]
        bbox: BoundingBox2D
        id: str

    @dataclass
    class Detection2DArray(IdlStruct, typename="vision_msgs::msg::dds_::Detection2DArray_"):
        header: Header
        detections: sequence[Detection2D]

    @dataclass
    class SmokeDetection(IdlStruct, typename="smoke_seg_msgs::msg::dds_::SmokeDetection_"):
        track_id: uint32
        score: float32
        peak: float32
        bbox: RegionOfInterest
        area_pixels: uint32
        area_fraction: float32
        centroid_x: float32
        centroid_y: float32
        base_x: float32
        base_y: float32
        base_azimuth: float64
        base_elevation: float64
        bearing_from_intrinsics: bool
        frames_seen: uint32
        first_seen: Time
        confirmed: bool

    @dataclass
    class SmokeDetectionArray(IdlStruct, typename="smoke_seg_msgs::msg::dds_::SmokeDetectionArray_"):
        header: Header
        image_width: uint32
        image_height: uint32
        model: str
        detections: sequence[SmokeDetection]

    @dataclass
    class SmokeLocation(IdlStruct, typename="smoke_seg_msgs::msg::dds_::SmokeLocation_"):
        header: Header
        track_id: uint32
        latitude: float64
        longitude: float64
        altitude: float64
        position_covariance: array[float64, 9]
        triangulated: bool
        bearing_count: uint32
        rejected_count: uint32
        baseline: float64
        rms_miss: float64
        range: float64

    @dataclass
    class SmokeAlert(IdlStruct, typename="smoke_seg_msgs::msg::dds_::SmokeAlert_"):
        header: Header
        active: bool
        confirmed_count: uint32
        max_area_fraction: float32
        seconds_since_first_confirmed: float64
        since: Time
        confidence: float32
        novelty: float32
        track_id: uint32
        area_fraction: float32
        start_area_fraction: float32
        location: sequence[SmokeLocation, 1]

    jazzy = get_typestore(Stores.ROS2_JAZZY)
    frames = [jazzy.deserialize_cdr(raw, msgtype) for _topic, msgtype, raw in bag_messages(a.bag, a.max_frames)]

    node = start_node(a.node, a.node_args, a.log)
    ts = typestore()
    report = {"sent": [], "received": {}, "node_exit": None}
    try:
        dp = DomainParticipant(0)
        reliable = Qos(Policy.Reliability.Reliable(max_blocking_time=duration(seconds=1)), Policy.History.KeepLast(10))
        writer = DataWriter(dp, Topic(dp, "rt/camera/image_raw", Image), qos=reliable)
        outputs = {
            "mask": ("rt/smoke_seg_node/mask", Image, "sensor_msgs/msg/Image"),
            "detections": ("rt/smoke_seg_node/detections", Detection2DArray, "vision_msgs/msg/Detection2DArray"),
            "smoke_detections": ("rt/smoke_seg_node/smoke_detections", SmokeDetectionArray, "smoke_seg_msgs/msg/SmokeDetectionArray"),
            "alert": ("rt/smoke_seg_node/alert", SmokeAlert, "smoke_seg_msgs/msg/SmokeAlert"),
        }
        readers = {k: DataReader(dp, Topic(dp, t, cls), qos=reliable) for k, (t, cls, _) in outputs.items()}
        got = {k: {} for k in outputs}

        def poll():
            for k, r in readers.items():
                for s in r.take(N=50):
                    if not hasattr(s, "header"):
                        continue
                    key = (s.header.stamp.sec, s.header.stamp.nanosec)
                    raw = s.serialize()
                    msg = ts.deserialize_cdr(raw, outputs[k][2])
                    summary = to_json(ts, outputs[k][2], msg)
                    if k == "mask":
                        summary = {"width": msg.width, "height": msg.height, "encoding": msg.encoding,
                                   "len": len(msg.data), "values": sorted(set(msg.data.tolist()[::97]))}
                    got[k][key] = summary

        deadline = time.time() + 30
        while time.time() < deadline:
            time.sleep(0.1)
            if writer.get_matched_subscriptions() and all(r.get_matched_publications() for r in readers.values()):
                break
        else:
            raise SystemExit("node not discovered within 30 s")
        time.sleep(1.0)
        for f in frames:
            img = Image(
                header=Header(stamp=Time(sec=f.header.stamp.sec, nanosec=f.header.stamp.nanosec), frame_id=f.header.frame_id),
                height=f.height, width=f.width, encoding=f.encoding, is_bigendian=f.is_bigendian, step=f.step,
                data=f.data.tobytes(),
            )
            key = (f.header.stamp.sec, f.header.stamp.nanosec)
            writer.write(img)
            report["sent"].append(list(key))
            t_end = time.time() + 20
            while time.time() < t_end and not all(key in got[k] for k in outputs):
                time.sleep(0.02)
                poll()
        report["received"] = {k: [[list(key), v] for key, v in got[k].items()] for k in outputs}
    finally:
        report["node_exit"] = stop_node(node)
    print(json.dumps(report))


if __name__ == "__main__":
    main()
