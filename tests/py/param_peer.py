"""An rclpy (ROS 2 Jazzy, Fast DDS) parameter client for the node, as `ros2 param` uses it: lists,
gets, describes and sets the node's parameters through its services, sends frames between sets to
see that the next frame uses the new value, records `/parameter_events`, stops the node with
SIGINT and prints a JSON report.

Run inside a private network namespace: `unshare -n python param_peer.py ...`.
"""
import time

from peers import bag_messages, node_peer_args, node_under_test, setup_loopback, spin_until, use_fastdds


def main():
    ap = node_peer_args(__doc__)
    a = ap.parse_args()

    setup_loopback()
    use_fastdds()
    frames = bag_messages(a.bag, 3)
    report = {"node_exit": None}
    with node_under_test(a, report) as node:
        import rclpy
        from rclpy.parameter import Parameter
        from rclpy.parameter_client import AsyncParameterClient
        from rclpy.qos import QoSProfile
        from rclpy.serialization import deserialize_message
        from diagnostic_msgs.msg import DiagnosticArray
        from rcl_interfaces.msg import ParameterEvent
        from sensor_msgs.msg import Image

        rclpy.init()
        peer = rclpy.create_node("param_peer")
        client = AsyncParameterClient(peer, "/smoke_seg_node")
        qos = QoSProfile(depth=10)
        pub = peer.create_publisher(Image, "/camera/image_raw", qos)
        masks, diag, events = {}, {}, []

        def on_mask(m):
            key = (m.header.stamp.sec, m.header.stamp.nanosec)
            masks[key] = sorted(set(bytes(m.data[:: max(1, len(m.data) // 5000)])))

        def on_diag(d):
            for s in d.status:
                if s.name.endswith(": pipeline"):
                    diag.update({kv.key: kv.value for kv in s.values})
                    diag["_received"] = diag.get("_received", 0) + 1

        def on_event(e):
            if e.node == "/smoke_seg_node":
                events.extend(p.name for p in e.changed_parameters)

        peer.create_subscription(Image, "/smoke_seg_node/mask", on_mask, qos)
        peer.create_subscription(DiagnosticArray, "/diagnostics", on_diag, qos)
        peer.create_subscription(ParameterEvent, "/parameter_events", on_event, QoSProfile(depth=100))

        def call(future):
            spin_until(peer, future.done, 10.0)
            return future.result()

        if not client.wait_for_services(timeout_sec=30.0):
            raise SystemExit("the node's parameter services did not appear within 30 s")
        spin_until(peer, lambda: pub.get_subscription_count() > 0, 30.0)
        time.sleep(1.0)

        report["list"] = sorted(call(client.list_parameters()).result.names)
        got = call(client.get_parameters(["threshold", "confirm_k", "model_path", "image_topics"])).values
        report["get"] = {
            "threshold": got[0].double_value,
            "confirm_k": got[1].integer_value,
            "model_path": got[2].string_value,
            "image_topics": list(got[3].string_array_value),
        }
        described = call(client.describe_parameters(["threshold", "model_path"])).descriptors
        report["describe"] = [{
            "name": d.name, "type": d.type, "description": d.description, "read_only": d.read_only,
            "float_range": [[r.from_value, r.to_value] for r in d.floating_point_range],
        } for d in described]
        report["types"] = list(call(client.get_parameter_types(["confirm_k", "image_topics"])).types)

        def set_one(name, value):
            r = call(client.set_parameters([Parameter(name, value=value)])).results[0]
            return {"successful": r.successful, "reason": r.reason}

        def frame_result(i):
            """Sends frame i, waits for its mask and a diagnostics message after it."""
            raw = frames[i][2]
            msg = deserialize_message(raw, Image)
            key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
            pub.publish(msg)
            spin_until(peer, lambda: key in masks, 20.0)
            n = diag.get("_received", 0)
            spin_until(peer, lambda: diag.get("_received", 0) >= n + 2, 5.0)
            return {"mask_values": masks.get(key), "alert_active": diag.get("alert_active")}

        report["frame0"] = frame_result(0)
        report["set_confirm_k"] = set_one("confirm_k", 2)
        report["frame1"] = frame_result(1)
        report["set_threshold_7"] = set_one("threshold", 7.0)
        report["set_model_path"] = set_one("model_path", "/tmp/other.onnx")
        report["set_confirm_k_above_n"] = set_one("confirm_k", 9)
        atomic = call(client.set_parameters_atomically(
            [Parameter("confirm_k", value=1), Parameter("confirm_n", value=0)])).result
        report["set_atomically_bad"] = {"successful": atomic.successful, "reason": atomic.reason}
        report["set_threshold_099"] = set_one("threshold", 0.99)
        report["frame2"] = frame_result(2)
        got = call(client.get_parameters(["threshold", "confirm_k", "model_path"])).values
        report["get_after"] = {
            "threshold": got[0].double_value,
            "confirm_k": got[1].integer_value,
            "model_path": got[2].string_value,
        }
        spin_until(peer, lambda: len(events) >= 2, 3.0)
        report["events"] = events
        peer.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":
    main()
