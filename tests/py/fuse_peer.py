"""Three vehicles' bearings over DDS into smoke_seg_fuse: an rclpy (ROS 2 Jazzy, Fast DDS) peer
publishes the smoke_seg_msgs/SmokeBearingArray messages of a JSON file (each on its vehicle's
topic, with the classes colcon generated), reads /fire_locations, stops the fuse node and prints
the last SmokeLocationArray as JSON.

Input JSON: {"messages": [{"topic", "sec", "nanosec", "bearings": [{...SmokeBearing fields}]}],
"expect_bearings": N}. Run inside a private network namespace: `unshare -n python fuse_peer.py ...`.
"""
import argparse
import json
import time

from peers import setup_loopback, spin_until, start_node, stop_node, use_fastdds


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--fuse", required=True)
    ap.add_argument("--fuse-args", default="")
    ap.add_argument("--input", required=True)
    ap.add_argument("--log", required=True)
    a = ap.parse_args()
    setup_loopback()
    use_fastdds()
    spec = json.load(open(a.input))
    report = {"last": None, "messages": 0}
    node = start_node(a.fuse, a.fuse_args, a.log)
    try:
        import rclpy
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from smoke_seg_msgs.msg import SmokeBearing, SmokeBearingArray, SmokeLocationArray

        rclpy.init()
        peer = rclpy.create_node("fuse_peer")
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        pubs = {}
        for m in spec["messages"]:
            if m["topic"] not in pubs:
                pubs[m["topic"]] = peer.create_publisher(SmokeBearingArray, m["topic"], qos)

        def on_fires(m):
            report["messages"] += 1
            report["last"] = [{"track_id": l.track_id, "latitude": l.latitude, "longitude": l.longitude,
                               "altitude": l.altitude, "bearings": l.bearing_count, "rejected": l.rejected_count,
                               "triangulated": l.triangulated, "baseline": l.baseline,
                               "position_covariance": list(l.position_covariance)} for l in m.locations]

        peer.create_subscription(SmokeLocationArray, "/fire_locations", on_fires, qos)
        ready = lambda: all(p.get_subscription_count() > 0 for p in pubs.values()) and peer.count_publishers("/fire_locations") > 0
        if not spin_until(peer, ready, 30.0):
            raise SystemExit("smoke_seg_fuse not discovered within 30 s")
        time.sleep(0.5)
        for m in spec["messages"]:
            msg = SmokeBearingArray()
            msg.header.stamp.sec = m["sec"]
            msg.header.stamp.nanosec = m["nanosec"]
            msg.header.frame_id = "wgs84"
            for b in m["bearings"]:
                sb = SmokeBearing()
                for k, v in b.items():
                    setattr(sb, k, v)
                msg.bearings.append(sb)
            pubs[m["topic"]].publish(msg)
            spin_until(peer, lambda: False, 0.005)
        total = lambda: report["last"] is not None and sum(l["bearings"] + l["rejected"] for l in report["last"]) >= spec["expect_bearings"]
        spin_until(peer, total, 30.0)
        peer.destroy_node()
        rclpy.shutdown()
    finally:
        report["fuse_exit"] = stop_node(node)
    print(json.dumps(report))


if __name__ == "__main__":
    main()
