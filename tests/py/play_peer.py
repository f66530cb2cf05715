"""`smoke_seg play` into the live node, inside a private network namespace: starts the node,
counts its masks with an rclpy subscriber while `smoke_seg play` publishes a bag, and prints a
JSON report (frames played, masks received, stamps)."""
import argparse
import subprocess
import time

from peers import node_under_test, setup_loopback, use_fastdds


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--node", required=True)
    ap.add_argument("--node-args", default="")
    ap.add_argument("--play", required=True, help="smoke_seg binary")
    ap.add_argument("--bag", required=True)
    ap.add_argument("--rate", default="60")
    ap.add_argument("--log", required=True)
    ap.add_argument("--clock", action="store_true", help="play with --clock; record /clock and /diagnostics stamps")
    a = ap.parse_args()
    setup_loopback()
    use_fastdds()
    import rclpy
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import Image

    report = {}
    with node_under_test(a, report) as node:
        rclpy.init()
        peer = rclpy.create_node("play_counter")
        stamps = []
        peer.create_subscription(Image, "/smoke_seg_node/mask", lambda m: stamps.append([m.header.stamp.sec, m.header.stamp.nanosec]), QoSProfile(depth=50))
        clock, diagnostics = [], []
        if a.clock:
            from diagnostic_msgs.msg import DiagnosticArray
            from rosgraph_msgs.msg import Clock
            from rclpy.qos import QoSReliabilityPolicy
            best_effort = QoSProfile(depth=100, reliability=QoSReliabilityPolicy.BEST_EFFORT)
            peer.create_subscription(Clock, "/clock", lambda m: clock.append(m.clock.sec + m.clock.nanosec * 1e-9), best_effort)
            peer.create_subscription(DiagnosticArray, "/diagnostics", lambda m: diagnostics.append(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9), QoSProfile(depth=50))
        t_end = time.time() + 30
        while time.time() < t_end and peer.count_publishers("/smoke_seg_node/mask") == 0:
            rclpy.spin_once(peer, timeout_sec=0.1)
        time.sleep(1.0)
        play = subprocess.Popen([a.play, "play", a.bag, "--rate", a.rate, "--wait", "15"] + (["--clock", "20"] if a.clock else []), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        while play.poll() is None:
            rclpy.spin_once(peer, timeout_sec=0.05)
        t_end = time.time() + 5
        while time.time() < t_end:
            rclpy.spin_once(peer, timeout_sec=0.05)
        report.update({"play_exit": play.returncode, "play_output": play.stdout.read(), "masks": stamps,
                       "clock": clock, "diagnostics": diagnostics})
        peer.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":
    main()
