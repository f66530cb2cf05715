"""An rclpy (ROS 2 Jazzy, Fast DDS) peer that flies the node: publishes a bag's messages in order
(sensor_msgs/NavSatFix on /fix, sensor_msgs/Imu on /imu/data, sensor_msgs/Image on
/camera/image_raw), waiting after each image for the node's outputs of that stamp, and reads
`~/fire_locations`, `~/fire_fix`, `~/bearings` and `~/alert` with the classes colcon generated (the decode path
`ros2 topic echo` uses) and the pose status of /diagnostics. Prints a JSON report.

Run inside a private network namespace: `unshare -n python pose_peer.py ...`.
"""
import time

from peers import bag_messages, node_peer_args, node_under_test, setup_loopback, spin_until, use_fastdds


def main():
    ap = node_peer_args(__doc__)
    ap.add_argument("--messages", type=int, default=1000)
    ap.add_argument("--tf-static", default="", help="JSON [[parent, child, [x, y, z], [qx, qy, qz, qw]], ...] "
                    "published once on /tf_static (transient local, as robot_state_publisher) before the flight")
    a = ap.parse_args()

    setup_loopback()
    use_fastdds()
    messages = bag_messages(a.bag, a.messages)
    report = {"sent": [], "smoke": {}, "alert": {}, "bearings": {}, "locations": [], "fixes": [], "pose_status": None}
    with node_under_test(a, report):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import QoSProfile
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import Image, Imu, NavSatFix
        from smoke_seg_msgs.msg import SmokeAlert, SmokeBearingArray, SmokeDetectionArray, SmokeLocationArray

        rclpy.init()
        peer = rclpy.create_node("pose_peer")
        qos = QoSProfile(depth=50)
        types = {"sensor_msgs/msg/Image": Image, "sensor_msgs/msg/NavSatFix": NavSatFix, "sensor_msgs/msg/Imu": Imu}
        pubs = {}
        for topic, msgtype, _raw in messages:
            if topic not in pubs:
                pubs[topic] = (peer.create_publisher(types[msgtype], topic, qos), types[msgtype])

        def key(h):
            return f"{h.stamp.sec}.{h.stamp.nanosec:09d}"

        def location(m):
            return {"stamp": key(m.header), "frame_id": m.header.frame_id, "track_id": m.track_id,
                    "latitude": m.latitude, "longitude": m.longitude, "altitude": m.altitude,
                    "position_covariance": list(m.position_covariance), "triangulated": m.triangulated,
                    "bearings": m.bearing_count, "rejected": m.rejected_count, "baseline": m.baseline, "range": m.range}

        def on_alert(m):
            report["alert"][key(m.header)] = {"active": m.active, "located": len(m.location) == 1,
                                              "location": location(m.location[0]) if m.location else None}

        def on_bearings(m):
            report["bearings"][key(m.header)] = [{"track_id": b.track_id, "confirmed": b.confirmed,
                                                  "latitude": b.latitude, "longitude": b.longitude, "altitude": b.altitude,
                                                  "azimuth": b.azimuth, "elevation": b.elevation, "sigma": b.sigma}
                                                 for b in m.bearings]

        def on_diagnostics(m):
            for s in m.status:
                if s.name.endswith(": pose"):
                    report["pose_status"] = {"level": int.from_bytes(s.level, "little") if isinstance(s.level, bytes) else int(s.level),
                                             "message": s.message, "values": {v.key: v.value for v in s.values}}

        peer.create_subscription(SmokeDetectionArray, "/smoke_seg_node/smoke_detections",
                                 lambda m: report["smoke"].__setitem__(key(m.header), len(m.detections)), qos)
        peer.create_subscription(SmokeAlert, "/smoke_seg_node/alert", on_alert, qos)
        peer.create_subscription(SmokeBearingArray, "/smoke_seg_node/bearings", on_bearings, qos)
        peer.create_subscription(SmokeLocationArray, "/smoke_seg_node/fire_locations",
                                 lambda m: report["locations"].extend(location(l) for l in m.locations), qos)
        peer.create_subscription(NavSatFix, "/smoke_seg_node/fire_fix",
                                 lambda m: report["fixes"].append({"frame_id": m.header.frame_id, "latitude": m.latitude,
                                                                   "status": m.status.status,
                                                                   "covariance_type": m.position_covariance_type}), qos)
        peer.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, qos)

        if a.tf_static:
            import json
            from geometry_msgs.msg import TransformStamped
            from rclpy.qos import DurabilityPolicy
            from tf2_msgs.msg import TFMessage
            latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
            tf_pub = peer.create_publisher(TFMessage, "/tf_static", latched)
            msg = TFMessage()
            for parent, child, xyz, q in json.loads(a.tf_static):
                t = TransformStamped()
                t.header.frame_id, t.child_frame_id = parent, child
                t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = xyz
                t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w = q
                msg.transforms.append(t)
            tf_pub.publish(msg)
            pubs["/tf_static"] = (tf_pub, TFMessage)
        ready = lambda: all(p.get_subscription_count() > 0 for p, _ in pubs.values()) and peer.count_publishers("/smoke_seg_node/fire_locations") > 0
        if not spin_until(peer, ready, 30.0):
            raise SystemExit("node not discovered within 30 s")
        # a transient-local sample published before the node's reader matched reaches it with the
        # writer's next heartbeat (Fast DDS: every 3 s), as a node started after
        # robot_state_publisher gets the URDF's transforms
        time.sleep(4.0 if a.tf_static else 1.0)
        for topic, _msgtype, raw in messages:
            pub, cls = pubs[topic]
            msg = deserialize_message(raw, cls)
            pub.publish(msg)
            if cls is Image:
                k = key(msg.header)
                report["sent"].append(k)
                spin_until(peer, lambda: k in report["smoke"] and k in report["alert"], 20.0)
            else:
                spin_until(peer, lambda: False, 0.02)
        spin_until(peer, lambda: report["pose_status"] is not None and report["pose_status"]["values"].get("images_with_pose", "0") != "0", 5.0)
        spin_until(peer, lambda: False, 1.5)
        peer.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":
    main()
