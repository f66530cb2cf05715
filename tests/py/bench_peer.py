"""Node throughput benchmark peer (rclpy, Fast DDS), inside a private network namespace:
streams the CompressedImage frames of a bag to the node at a fixed rate (faster than the node
can keep up with, so its latest-wins pipeline runs flat out), for a fixed time, and measures the
masks that come back: processed frames per second over the steady part, and end-to-end latency
(publish to mask arrival, same clock). Prints one JSON line.
"""
import argparse
import json
import time

from peers import bag_messages, setup_loopback, start_node, stop_node, use_fastdds


def pct(v, p):
    if not v:
        return 0.0
    v = sorted(v)
    k = max(1, min(len(v), int(-(-p / 100.0 * len(v) // 1))))
    return v[k - 1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--node", required=True)
    ap.add_argument("--node-args", default="")
    ap.add_argument("--bag", required=True)
    ap.add_argument("--rate", type=float, default=10.0)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--warmup", type=float, default=5.0)
    ap.add_argument("--log", required=True)
    a = ap.parse_args()
    setup_loopback()
    use_fastdds()
    raws = [raw for _topic, _type, raw in bag_messages(a.bag, 20)]
    node = start_node(a.node, a.node_args, a.log)
    out = {}
    try:
        import rclpy
        from rclpy.qos import QoSProfile
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import CompressedImage, Image

        rclpy.init()
        peer = rclpy.create_node("bench_peer")
        pub = peer.create_publisher(CompressedImage, "/camera/image_raw/compressed", QoSProfile(depth=10))
        sent_at = {}
        arrivals = []

        def on_mask(m):
            key = (m.header.stamp.sec, m.header.stamp.nanosec)
            if key in sent_at:
                arrivals.append((time.monotonic(), time.monotonic() - sent_at[key]))

        peer.create_subscription(Image, "/smoke_seg_node/mask", on_mask, QoSProfile(depth=10))
        from diagnostic_msgs.msg import DiagnosticArray

        stage_reports = []

        def on_diag(d):
            for st in d.status:
                kv = {v.key: v.value for v in st.values}
                if st.name.endswith(": pipeline") and float(kv.get("processed_rate_hz", "0")) > 0:
                    stage_reports.append((time.monotonic(), {k[6:-7]: float(v) for k, v in kv.items()
                                                             if k.startswith("stage_") and k.endswith("_p50_ms")}))

        peer.create_subscription(DiagnosticArray, "/diagnostics", on_diag, QoSProfile(depth=10))
        deadline = time.time() + 30
        while time.time() < deadline and not (pub.get_subscription_count() and peer.count_publishers("/smoke_seg_node/mask")):
            rclpy.spin_once(peer, timeout_sec=0.1)
        time.sleep(1.0)
        msgs = [deserialize_message(r, CompressedImage) for r in raws]
        period = 1.0 / a.rate
        t0 = time.monotonic()
        i = 0
        next_t = t0
        while time.monotonic() - t0 < a.seconds:
            now = time.monotonic()
            if now >= next_t:
                m = msgs[i % len(msgs)]
                # a unique stamp per send, so every mask maps to one send
                m.header.stamp.sec = 1_600_000_000 + i
                m.header.stamp.nanosec = 0
                sent_at[(m.header.stamp.sec, 0)] = time.monotonic()
                pub.publish(m)
                i += 1
                next_t += period
            rclpy.spin_once(peer, timeout_sec=max(0.0, min(0.005, next_t - time.monotonic())))
        t_end = time.monotonic() + 3
        while time.monotonic() < t_end:
            rclpy.spin_once(peer, timeout_sec=0.05)
        steady = [(t, l) for t, l in arrivals if t - t0 >= a.warmup and t - t0 <= a.seconds]
        span = a.seconds - a.warmup
        lat = [l * 1e3 for _, l in steady]
        steady_stages = [r for t, r in stage_reports if t - t0 >= a.warmup and t - t0 <= a.seconds]
        stages = {k: pct([r[k] for r in steady_stages], 50) for k in (steady_stages[0] if steady_stages else {})}
        out = {"sent": i, "masks": len(arrivals), "steady_masks": len(steady), "fps": len(steady) / span,
               "latency_p50_ms": pct(lat, 50), "latency_p99_ms": pct(lat, 99), "send_rate_hz": a.rate,
               "stage_p50_ms": stages}
        peer.destroy_node()
        rclpy.shutdown()
    finally:
        stop_node(node)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
