"""Two namespaced smoke_seg nodes and smoke_seg_fuse in one private network namespace, wired by
`__ns` alone: the nodes run with `-r __ns:=/uav1` and `/uav2` and their default (relative) input
names; an rclpy peer flies the same recorded flight for both (the bag's /fix, /imu/data and
/camera/image_raw sent to /uavN/fix, /uavN/imu/data and /uavN/image_raw), waits for each node's
~/bearings of every frame, and reads the fuse node's /fire_locations. Prints a JSON report."""
import argparse
import json

from peers import bag_messages, setup_loopback, spin_until, start_node, stop_node, use_fastdds

UAVS = ("uav1", "uav2")
RENAME = {"/fix": "fix", "/imu/data": "imu/data", "/camera/image_raw": "image_raw"}


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--node", required=True)
    ap.add_argument("--node-args", default="")
    ap.add_argument("--fuse", required=True)
    ap.add_argument("--fuse-args", default="")
    ap.add_argument("--bag", required=True)
    ap.add_argument("--log-dir", required=True)
    a = ap.parse_args()
    setup_loopback()
    use_fastdds()
    messages = bag_messages(a.bag, 1000)
    report = {"bearings": {u: 0 for u in UAVS}, "fires": None, "fire_messages": 0}
    nodes = {u: start_node(a.node, f"-r __ns:=/{u} {a.node_args}", f"{a.log_dir}/{u}.log") for u in UAVS}
    topics = ",".join(f"/{u}/smoke_seg_node/bearings" for u in UAVS)
    fuse = start_node(a.fuse, f"-p bearing_topics:=[{topics}] -p publish_period:=0.5 {a.fuse_args}", f"{a.log_dir}/fuse.log")
    try:
        import rclpy
        from rclpy.qos import QoSProfile
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import Image, Imu, NavSatFix
        from smoke_seg_msgs.msg import SmokeBearingArray, SmokeLocationArray

        rclpy.init()
        peer = rclpy.create_node("fleet_peer")
        qos = QoSProfile(depth=50)
        types = {"sensor_msgs/msg/Image": Image, "sensor_msgs/msg/NavSatFix": NavSatFix, "sensor_msgs/msg/Imu": Imu}
        pubs = {}
        for u in UAVS:
            for topic, msgtype, _raw in messages:
                name = f"/{u}/{RENAME[topic]}"
                if name not in pubs:
                    pubs[name] = peer.create_publisher(types[msgtype], name, qos)

            def on_bearings(m, u=u):
                report["bearings"][u] += 1
            peer.create_subscription(SmokeBearingArray, f"/{u}/smoke_seg_node/bearings", on_bearings, qos)

        def on_fires(m):
            report["fire_messages"] += 1
            report["fires"] = [{"track_id": l.track_id, "latitude": l.latitude, "longitude": l.longitude,
                                "altitude": l.altitude, "bearings": l.bearing_count, "triangulated": l.triangulated}
                               for l in m.locations]
        peer.create_subscription(SmokeLocationArray, "/fire_locations", on_fires, qos)
        ready = lambda: all(p.get_subscription_count() > 0 for p in pubs.values()) and peer.count_publishers("/fire_locations") > 0
        if not spin_until(peer, ready, 40.0):
            raise SystemExit("nodes not discovered within 40 s: " + json.dumps({n: p.get_subscription_count() for n, p in pubs.items()}))
        spin_until(peer, lambda: False, 1.0)
        images = 0
        for topic, msgtype, raw in messages:
            for u in UAVS:
                pubs[f"/{u}/{RENAME[topic]}"].publish(deserialize_message(raw, types[msgtype]))
            if types[msgtype] is Image:
                images += 1
                spin_until(peer, lambda: all(report["bearings"][u] >= images - 1 for u in UAVS), 20.0)
            else:
                spin_until(peer, lambda: False, 0.02)
        report["images"] = images
        n = report["fire_messages"]
        spin_until(peer, lambda: report["fire_messages"] > n + 1, 10.0)
        peer.destroy_node()
        rclpy.shutdown()
    finally:
        report["exits"] = {u: stop_node(p) for u, p in nodes.items()}
        report["fuse_exit"] = stop_node(fuse)
    print(json.dumps(report))


if __name__ == "__main__":
    main()
