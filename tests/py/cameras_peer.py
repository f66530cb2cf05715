"""Two cameras into one node, inside a private network namespace: an rclpy peer sends the bag's
frames to `front/image_raw` (every frame, waiting for each frame's alert) and one frame to
`rear/image_raw`, reads `~/front/alert`, `~/rear/alert` and /diagnostics, stops the node with
SIGINT and prints a JSON report."""
from peers import bag_messages, node_peer_args, node_under_test, setup_loopback, spin_until, use_fastdds


def main():
    ap = node_peer_args(__doc__)
    ap.add_argument("--frames", type=int, default=6)
    a = ap.parse_args()
    setup_loopback()
    use_fastdds()
    frames = [raw for (_t, ty, raw) in bag_messages(a.bag, 50) if ty == "sensor_msgs/msg/Image"][: a.frames]
    report = {"alerts": {"front": [], "rear": []}, "inputs": {}}
    with node_under_test(a, report):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import QoSProfile
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import Image
        from smoke_seg_msgs.msg import SmokeAlert

        rclpy.init()
        peer = rclpy.create_node("cameras_peer")
        qos = QoSProfile(depth=20)
        pubs = {c: peer.create_publisher(Image, f"/{c}/image_raw", qos) for c in ("front", "rear")}
        for c in ("front", "rear"):
            peer.create_subscription(
                SmokeAlert, f"/smoke_seg_node/{c}/alert",
                lambda m, c=c: report["alerts"][c].append({"active": m.active, "track_id": m.track_id,
                                                           "stamp": m.header.stamp.sec}), qos)

        def on_diag(d):
            for s in d.status:
                if ": input " in s.name:
                    report["inputs"][s.name.split(": input ")[1]] = {kv.key: kv.value for kv in s.values}

        peer.create_subscription(DiagnosticArray, "/diagnostics", on_diag, qos)
        ready = lambda: all(p.get_subscription_count() > 0 for p in pubs.values())
        if not spin_until(peer, ready, 30):
            raise SystemExit("node not discovered within 30 s")
        spin_until(peer, lambda: False, 1.0)
        for i, raw in enumerate(frames):
            pubs["front"].publish(deserialize_message(raw, Image))
            spin_until(peer, lambda: len(report["alerts"]["front"]) > i, 20)
        pubs["rear"].publish(deserialize_message(frames[0], Image))
        spin_until(peer, lambda: len(report["alerts"]["rear"]) > 0, 20)
        spin_until(peer, lambda: len(report["inputs"]) == 2 and report["inputs"].get("/rear/image_raw", {}).get("window_rate_hz", "0.00") != "0.00", 5)
        peer.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":
    main()
