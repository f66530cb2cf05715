"""An rclpy (ROS 2 Jazzy, Fast DDS) lifecycle client for the node started with `-p managed:=true`,
as `ros2 lifecycle` uses it: walks configure -> activate -> deactivate -> activate -> shutdown
through `~/change_state`, asks `~/get_state` and `~/get_available_transitions` on the way, sends a
frame in each state to see whether a mask comes back, records `~/transition_event`, and prints a
JSON report (the node should end by itself after shutdown).

Run inside a private network namespace: `unshare -n python lifecycle_peer.py ...`.
"""
import json
import time

from peers import bag_messages, node_peer_args, setup_loopback, spin_until, start_node, stop_node, use_fastdds


def main():
    ap = node_peer_args(__doc__)
    a = ap.parse_args()

    setup_loopback()
    use_fastdds()
    frames = bag_messages(a.bag, 5)
    node = start_node(a.node, a.node_args, a.log)
    report = {"steps": [], "events": []}
    try:
        import rclpy
        from lifecycle_msgs.msg import Transition, TransitionEvent
        from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState
        from rclpy.qos import QoSProfile
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import Image

        rclpy.init()
        peer = rclpy.create_node("lifecycle_peer")
        change = peer.create_client(ChangeState, "/smoke_seg_node/change_state")
        get_state = peer.create_client(GetState, "/smoke_seg_node/get_state")
        available = peer.create_client(GetAvailableTransitions, "/smoke_seg_node/get_available_transitions")
        qos = QoSProfile(depth=10)
        pub = peer.create_publisher(Image, "/camera/image_raw", qos)
        masks = set()
        peer.create_subscription(
            Image, "/smoke_seg_node/mask", lambda m: masks.add((m.header.stamp.sec, m.header.stamp.nanosec)), qos
        )
        peer.create_subscription(
            TransitionEvent,
            "/smoke_seg_node/transition_event",
            lambda e: report["events"].append([e.transition.id, e.start_state.label, e.goal_state.label]),
            qos,
        )

        def call(client, request):
            future = client.call_async(request)
            spin_until(peer, future.done, 20.0)
            return future.result()

        for c in (change, get_state, available):
            if not c.wait_for_service(timeout_sec=30.0):
                raise SystemExit(f"{c.srv_name} did not appear within 30 s")

        def state():
            return call(get_state, GetState.Request()).current_state.label

        def frame_answered(i, wait):
            """Sends frame i; whether its mask came within `wait` seconds."""
            msg = deserialize_message(frames[i][2], Image)
            key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
            pub.publish(msg)
            return spin_until(peer, lambda: key in masks, wait)

        def transition(tid):
            ok = call(change, ChangeState.Request(transition=Transition(id=tid))).success
            after = state()
            labels = sorted(t.transition.label for t in call(available, GetAvailableTransitions.Request()).available_transitions)
            report["steps"].append({"transition": tid, "success": ok, "state": after, "available": labels})
            return ok

        report["initial"] = state()
        transition(Transition.TRANSITION_CONFIGURE)
        spin_until(peer, lambda: pub.get_subscription_count() > 0, 20.0)
        time.sleep(1.0)
        report["inactive_answered"] = frame_answered(0, 3.0)
        transition(Transition.TRANSITION_ACTIVATE)
        report["active_answered"] = frame_answered(1, 20.0)
        transition(Transition.TRANSITION_DEACTIVATE)
        report["deactivated_answered"] = frame_answered(2, 3.0)
        transition(Transition.TRANSITION_ACTIVATE)
        report["reactivated_answered"] = frame_answered(3, 20.0)
        report["configure_while_active"] = call(
            change, ChangeState.Request(transition=Transition(id=Transition.TRANSITION_CONFIGURE))
        ).success
        shutdown = call(change, ChangeState.Request(transition=Transition(id=Transition.TRANSITION_ACTIVE_SHUTDOWN)))
        report["shutdown"] = shutdown.success
        spin_until(peer, lambda: len(report["events"]) >= 10, 3.0)
        try:
            report["exit_after_shutdown"] = node.wait(timeout=10)
        except Exception:
            report["exit_after_shutdown"] = None
        peer.destroy_node()
        rclpy.shutdown()
    finally:
        if node.poll() is None:
            report["node_exit"] = stop_node(node)
        else:
            node.log_file.close()
            report["node_exit"] = node.returncode
    print(json.dumps(report))


if __name__ == "__main__":
    main()
