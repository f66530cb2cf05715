"""An rclpy (ROS 2 Jazzy, Fast DDS) peer for the node: publishes the frames of a recorded bag,
one at a time, waits for the node's mask of each, optionally sends malformed messages between
good ones, reads /diagnostics, stops the node with SIGINT and prints a JSON report.

Run inside a private network namespace: `unshare -n python rclpy_peer.py ...`.
"""
import argparse
import time

from peers import bag_messages, node_under_test, setup_loopback, use_fastdds


def png_bomb(w, h):
    """A PNG declaring w x h RGB pixels whose data starts with ten zero rows (a few hundred bytes)."""
    import struct
    import zlib

    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    rows = zlib.compress(b"\0" * ((w * 3 + 1) * 10))
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", rows)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--node", required=True, help="smoke_seg_node binary")
    ap.add_argument("--node-args", default="", help="extra ROS arguments for the node")
    ap.add_argument("--bag", required=True)
    ap.add_argument("--max-frames", type=int, default=8)
    ap.add_argument("--malformed", action="store_true")
    ap.add_argument("--overlay", action="store_true", help="also subscribe to ~/overlay")
    ap.add_argument("--log", required=True)
    ap.add_argument("--frame-timeout", type=float, default=20.0)
    a = ap.parse_args()

    setup_loopback()
    use_fastdds()

    frames = bag_messages(a.bag, a.max_frames)

    report = {"sent": [], "masks": [], "overlays": [], "bad_sent": {}, "diagnostics": None, "node_exit": None,
              "rosout": []}
    with node_under_test(a, report) as node:
        import rclpy
        from rclpy.qos import QoSProfile
        from rclpy.serialization import deserialize_message
        from diagnostic_msgs.msg import DiagnosticArray
        from rcl_interfaces.msg import Log
        from sensor_msgs.msg import CompressedImage, Image

        rclpy.init()
        peer = rclpy.create_node("rclpy_peer")
        qos = QoSProfile(depth=10)
        pub_img = peer.create_publisher(Image, "/camera/image_raw", qos)
        # a second camera: one camera is one input, raw or compressed
        pub_cmp = peer.create_publisher(CompressedImage, "/camera2/image_raw/compressed", qos)
        masks = {}

        def on_mask(m):
            key = (m.header.stamp.sec, m.header.stamp.nanosec)
            vals = sorted(set(bytes(m.data[:: max(1, len(m.data) // 20000)])))
            masks[key] = {"stamp": list(key), "width": m.width, "height": m.height, "encoding": m.encoding,
                          "step": m.step, "len": len(m.data), "values": vals, "frame_id": m.header.frame_id}

        diag = {}

        def on_diag(d):
            for s in d.status:
                if s.name.endswith(": pipeline"):
                    diag["last"] = {kv.key: kv.value for kv in s.values}
                    diag["level"] = int.from_bytes(s.level, "little") if isinstance(s.level, bytes) else int(s.level)

        overlays = {}

        def on_overlay(m):
            key = (m.header.stamp.sec, m.header.stamp.nanosec)
            overlays[key] = {"stamp": list(key), "width": m.width, "height": m.height, "encoding": m.encoding, "len": len(m.data)}

        peer.create_subscription(Image, "/smoke_seg_node/mask", on_mask, qos)
        if a.overlay:
            peer.create_subscription(Image, "/smoke_seg_node/overlay", on_overlay, qos)
        peer.create_subscription(DiagnosticArray, "/diagnostics", on_diag, qos)

        def on_log(m):
            if m.name == "smoke_seg_node":
                report["rosout"].append([int.from_bytes(m.level, "little") if isinstance(m.level, bytes) else int(m.level), m.msg])

        peer.create_subscription(Log, "/rosout", on_log, QoSProfile(depth=100))

        deadline = time.time() + 30
        while time.time() < deadline:
            rclpy.spin_once(peer, timeout_sec=0.1)
            if (pub_img.get_subscription_count() > 0 and pub_cmp.get_subscription_count() > 0
                    and peer.count_publishers("/smoke_seg_node/mask") > 0):
                break
        else:
            raise SystemExit("node not discovered within 30 s")
        time.sleep(1.0)

        def bad_messages():
            b = Image(height=4, width=4, encoding="bgr8", step=12, data=bytes(10))  # step/size/data disagree
            yield "bad_layout", pub_img, b
            yield "unknown_encoding", pub_img, Image(height=2, width=2, encoding="yuv411", step=4, data=bytes(8))
            yield "zero_size", pub_img, Image(height=0, width=0, encoding="bgr8", step=0, data=b"")
            yield "corrupt_compressed", pub_cmp, CompressedImage(format="jpeg", data=b"\xff\xd8\xff\xe0garbage")
            yield "too_large", pub_cmp, CompressedImage(format="png", data=png_bomb(12000, 12000))

        bad = list(bad_messages()) if a.malformed else []
        for i, (topic, msgtype, raw) in enumerate(frames):
            cls = Image if msgtype == "sensor_msgs/msg/Image" else CompressedImage
            msg = deserialize_message(raw, cls)
            key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
            (pub_img if cls is Image else pub_cmp).publish(msg)
            report["sent"].append({"stamp": list(key), "topic": topic})
            t_end = time.time() + a.frame_timeout
            while (key not in masks or (a.overlay and key not in overlays)) and time.time() < t_end:
                rclpy.spin_once(peer, timeout_sec=0.05)
            if i < len(bad):
                kind, pub, m = bad[i]
                pub.publish(m)
                report["bad_sent"][kind] = report["bad_sent"].get(kind, 0) + 1
                t_end = time.time() + 0.5
                while time.time() < t_end:
                    rclpy.spin_once(peer, timeout_sec=0.05)
        # two diagnostics periods so the last one counts everything
        t_end = time.time() + 2.5
        while time.time() < t_end:
            rclpy.spin_once(peer, timeout_sec=0.05)
        report["masks"] = list(masks.values())
        report["overlays"] = list(overlays.values())
        report["diagnostics"] = diag.get("last")
        peer.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":
    main()
