"""The node through the real ROS 2 Jazzy command line (`ros2 launch`, `ros2 run`, `ros2 topic`,
`ros2 param`, from ../shared/peers) and an rclpy peer, inside a private network namespace.

  --mode launch  `ros2 launch smoke_seg_node smoke_seg_node.launch.yaml namespace:=uav1` from the
                 colcon install (or `ros2 launch <file>` from the source tree with --launch-file):
                 frames on /uav1/image_raw (the node's relative default under its namespace),
                 `ros2 topic echo --once` of /uav1/smoke_seg_node/alert, `ros2 topic info -v`,
                 `ros2 param get use_sim_time`, then SIGINT to `ros2 launch`.
  --mode run     `ros2 run smoke_seg_node smoke_seg_node` under /uav2 with use_sim_time:=true: an
                 rclpy /clock publisher (rosgraph_msgs/Clock), frames, /diagnostics read by rclpy:
                 stamps follow the clock; the input's status goes OK -> STALE -> OK when the camera
                 stops and starts again.

Prints one JSON report.
"""
import argparse
import json
import os
import subprocess
import time

from peers import bag_messages, setup_loopback, start_process, stop_node, use_fastdds


def ros2_argv(sources, args):
    """`ros2 ARGS` in a shell that has sourced each colcon install's setup.bash."""
    sourced = " && ".join(f"source {s}/setup.bash" for s in sources)
    return ["bash", "-c", f"{sourced} && exec ros2 {args}"]


def ros2(sources, args, timeout=60):
    """Runs `ros2 ARGS` with the installs sourced; (exit code, stdout + stderr)."""
    try:
        out = subprocess.run(ros2_argv(sources, args), capture_output=True, text=True, timeout=timeout)
        return out.returncode, out.stdout + out.stderr
    except subprocess.TimeoutExpired as e:
        return "timeout", (e.stdout or b"").decode(errors="replace") if isinstance(e.stdout, bytes) else str(e.stdout)


def start(sources, args, log_path):
    """`ros2 ARGS` in a process group of its own (stopped by `stop_node` as by Ctrl-C)."""
    return start_process(ros2_argv(sources, args), log_path, own_group=True)


def level(s):
    return int.from_bytes(s.level, "little") if isinstance(s.level, bytes) else int(s.level)


class Peer:
    """An rclpy node that sends the bag's frames to `camera` and keeps the node's /diagnostics."""

    def __init__(self, camera, frames):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import QoSProfile
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import Image

        rclpy.init()
        self.rclpy = rclpy
        self.node = rclpy.create_node("cli_peer")
        self.pub = self.node.create_publisher(Image, camera, QoSProfile(depth=5))
        self.images = [deserialize_message(raw, Image) for (_t, ty, raw) in frames if ty == "sensor_msgs/msg/Image"]
        self.diagnostics = []
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, QoSProfile(depth=50))
        self.sent = 0

    def spin(self, seconds):
        end = time.time() + seconds
        while time.time() < end:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)

    def send(self, seconds, hz=4.0, stamp=None):
        """Sends frames at `hz` for `seconds` (each stamped by `stamp()` when given)."""
        end = time.time() + seconds
        while time.time() < end:
            img = self.images[self.sent % len(self.images)]
            if stamp is not None:
                img.header.stamp = stamp()
            self.pub.publish(img)
            self.sent += 1
            self.spin(1.0 / hz)

    def wait_for(self, done, timeout):
        end = time.time() + timeout
        while not done() and time.time() < end:
            self.spin(0.1)
        return done()

    def statuses(self, since=0):
        return [(d.header.stamp.sec + d.header.stamp.nanosec * 1e-9, [(s.name, level(s), s.message) for s in d.status])
                for d in self.diagnostics[since:]]


def launch_mode(a, sources, frames, report):
    launch = (f"launch {a.launch_file}" if a.launch_file else "launch smoke_seg_node smoke_seg_node.launch.yaml")
    # ros2 launch refuses an empty argument value: no model_path is the launch file's default
    model = f" model_path:={a.model}" if a.model else ""
    proc = start(sources, f"{launch} namespace:=uav1{model}", a.log)
    peer = Peer("/uav1/image_raw", frames)
    try:
        report["subscribed"] = peer.wait_for(lambda: peer.pub.get_subscription_count() > 0, 60)
        echo = subprocess.Popen(
            ros2_argv(sources, "topic echo --once --no-daemon /uav1/smoke_seg_node/alert smoke_seg_msgs/msg/SmokeAlert"),
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        end = time.time() + 60
        while echo.poll() is None and time.time() < end:
            peer.send(0.5)
        if echo.poll() is None:
            echo.kill()
        report["echo"] = echo.communicate()[0]
        report["echo_exit"] = echo.returncode
        report["info"] = ros2(sources, "topic info -v --no-daemon /uav1/smoke_seg_node/alert")
        report["param"] = ros2(sources, "param get --no-daemon /uav1/smoke_seg_node use_sim_time")
        report["nodes"] = ros2(sources, "node list --no-daemon")
    finally:
        report["exit"] = stop_node(proc, timeout=20)
        report["sent"] = peer.sent
        report["log"] = open(a.log).read()


def run_mode(a, sources, frames, report):
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock
    from builtin_interfaces.msg import Time

    args = (f"run smoke_seg_node smoke_seg_node --ros-args -r __ns:=/uav2 -p use_sim_time:=true "
            f"-p model_path:={a.model} -p stale_after:=2.0 -p diagnostics_period:=0.5 -p diagnostics_window:=3.0")
    proc = start(sources, args, a.log)
    peer = Peer("/uav2/image_raw", frames)
    clock_pub = peer.node.create_publisher(Clock, "/clock", QoSProfile(depth=1))
    sim = {"t": 1_000_000.0, "last": time.time()}

    def tick():
        # simulated time runs at 10x from 1e6 s
        now = time.time()
        sim["t"] += (now - sim["last"]) * 10.0
        sim["last"] = now
        t = Time(sec=int(sim["t"]), nanosec=int((sim["t"] % 1) * 1e9))
        clock_pub.publish(Clock(clock=t))
        return t

    timer = peer.node.create_timer(0.05, tick)
    try:
        report["subscribed"] = peer.wait_for(lambda: peer.pub.get_subscription_count() > 0, 60)
        report["param"] = ros2(sources, "param get --no-daemon /uav2/smoke_seg_node use_sim_time")
        phases = {}
        for phase, camera_on, seconds in [("on", True, 6.0), ("off", False, 5.0), ("again", True, 5.0)]:
            first = len(peer.diagnostics)
            if camera_on:
                peer.send(seconds, stamp=tick)
            else:
                peer.spin(seconds)
            phases[phase] = {"statuses": peer.statuses(first), "clock": sim["t"]}
        report["phases"] = phases
    finally:
        timer.cancel()
        report["exit"] = stop_node(proc, timeout=20)
        report["sent"] = peer.sent
        report["log"] = open(a.log).read()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--mode", choices=["launch", "run"], required=True)
    ap.add_argument("--source", action="append", default=[], help="a colcon install to source (repeatable)")
    ap.add_argument("--launch-file", default="", help="launch this file instead of the package's")
    ap.add_argument("--model", required=True)
    ap.add_argument("--bag", required=True)
    ap.add_argument("--log", required=True)
    a = ap.parse_args()
    setup_loopback()
    use_fastdds()
    os.environ["ROS_LOG_DIR"] = os.path.dirname(a.log)
    frames = bag_messages(a.bag, 6)
    report = {}
    (launch_mode if a.mode == "launch" else run_mode)(a, a.source, frames, report)
    print(json.dumps(report))


if __name__ == "__main__":
    main()
