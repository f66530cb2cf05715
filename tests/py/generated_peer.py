"""An rclpy (ROS 2 Jazzy, Fast DDS) subscriber that decodes the node's outputs with the message
classes colcon generated (smoke_seg_msgs, and the test-only vision_msgs): the decode path
`ros2 topic echo` uses. Publishes a bag's frames one at a time, records `~/smoke_detections`,
`~/alert`, `~/detections` of each and the latched `~/label_info`, stops the node with SIGINT and
prints a JSON report. Needs PYTHONPATH and LD_LIBRARY_PATH of the colcon install (tests/src/lib.rs,
`colcon_env`).

Run inside a private network namespace: `unshare -n python generated_peer.py ...`.
"""
import time

from peers import bag_messages, node_peer_args, node_under_test, setup_loopback, spin_until, use_fastdds


def main():
    ap = node_peer_args(__doc__)
    ap.add_argument("--frames", type=int, default=3)
    a = ap.parse_args()

    setup_loopback()
    use_fastdds()
    frames = bag_messages(a.bag, a.frames)
    report = {"sent": [], "smoke": {}, "alert": {}, "detections": {}, "label_info": None}
    with node_under_test(a, report) as node:
        import rclpy
        from rclpy.qos import DurabilityPolicy, QoSProfile
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import Image
        from smoke_seg_msgs.msg import SmokeAlert, SmokeDetectionArray
        from vision_msgs.msg import Detection2DArray, LabelInfo

        rclpy.init()
        peer = rclpy.create_node("generated_peer")
        qos = QoSProfile(depth=10)
        pub = peer.create_publisher(Image, "/camera/image_raw", qos)

        def key(h):
            return f"{h.stamp.sec}.{h.stamp.nanosec:09d}"

        def on_smoke(m):
            report["smoke"][key(m.header)] = {
                "frame_id": m.header.frame_id, "width": m.image_width, "height": m.image_height, "model": m.model,
                "detections": [{
                    "track_id": d.track_id, "score": d.score, "bbox": [d.bbox.x_offset, d.bbox.y_offset, d.bbox.width, d.bbox.height],
                    "area_fraction": d.area_fraction, "frames_seen": d.frames_seen, "confirmed": d.confirmed,
                    "bearing_from_intrinsics": d.bearing_from_intrinsics,
                } for d in m.detections],
            }

        def on_alert(m):
            report["alert"][key(m.header)] = {"active": m.active, "confirmed_count": m.confirmed_count,
                                              "max_area_fraction": m.max_area_fraction}

        def on_detections(m):
            report["detections"][key(m.header)] = [{
                "center": [d.bbox.center.position.x, d.bbox.center.position.y], "size": [d.bbox.size_x, d.bbox.size_y],
                "class_id": [r.hypothesis.class_id for r in d.results], "score": [r.hypothesis.score for r in d.results],
            } for d in m.detections]

        def on_label_info(m):
            report["label_info"] = {"class_map": [[c.class_id, c.class_name] for c in m.class_map], "threshold": m.threshold}

        peer.create_subscription(SmokeDetectionArray, "/smoke_seg_node/smoke_detections", on_smoke, qos)
        peer.create_subscription(SmokeAlert, "/smoke_seg_node/alert", on_alert, qos)
        peer.create_subscription(Detection2DArray, "/smoke_seg_node/detections", on_detections, qos)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        peer.create_subscription(LabelInfo, "/smoke_seg_node/label_info", on_label_info, latched)

        if not spin_until(peer, lambda: pub.get_subscription_count() > 0 and peer.count_publishers("/smoke_seg_node/alert") > 0, 30.0):
            raise SystemExit("node not discovered within 30 s")
        time.sleep(1.0)
        for _topic, _type, raw in frames:
            msg = deserialize_message(raw, Image)
            k = key(msg.header)
            pub.publish(msg)
            report["sent"].append(k)
            spin_until(peer, lambda: all(k in report[t] for t in ("smoke", "alert", "detections")), 20.0)
        spin_until(peer, lambda: report["label_info"] is not None, 5.0)
        peer.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":
    main()
