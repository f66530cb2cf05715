"""DDS-Security in a private network namespace: the node and `smoke_seg play` built with the
`security` feature, secured with an SROS2-style keystore (scripts/make_keystore.sh), against
participants without credentials (an rclpy publisher and subscriber on Fast DDS, whose PyPI
build has no security, and an unsecured `smoke_seg play`) and a secured publisher whose
permissions lack the camera topic. Prints one JSON report: per scenario, what the node logged
at exit (frames received and processed) and what each peer saw."""
import argparse
import json
import os
import re
import signal
import subprocess
import time

from peers import bag_messages, setup_loopback, use_fastdds

CAMERA = "/camera/image_raw/compressed"
NODE_ARGS = ["-p", "image_topics:=[]", "-p", f"compressed_topics:=[{CAMERA}]", "-p", "input_height:=288", "-p", "input_width:=512"]


def secured(keystore, enclave=None):
    env = dict(os.environ, ROS_SECURITY_KEYSTORE=keystore, ROS_SECURITY_ENABLE="true", ROS_SECURITY_STRATEGY="Enforce")
    if enclave:
        env["ROS_SECURITY_ENCLAVE_OVERRIDE"] = enclave
    return env


def plain():
    return {k: v for k, v in os.environ.items() if not k.startswith("ROS_SECURITY_")}


def start(cmd, env, log_path):
    log = open(log_path, "w")
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)
    proc.log_file = log
    return proc


def stop(proc, log_path):
    """SIGINT, then up to 45 s to stop (a loaded CI machine may still be on the queued frames);
    a node that did not stop cleanly leaves its log's first and last lines in the report."""
    proc.send_signal(signal.SIGINT)
    try:
        code = proc.wait(timeout=45)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        code = "killed"
    proc.log_file.close()
    text = open(log_path).read()
    lines = text.splitlines()
    m = re.search(r"stopped received=(\d+) processed=(\d+)", text)
    report = {"exit": code, "received": int(m.group(1)) if m else None, "processed": int(m.group(2)) if m else None,
              "security_line": next((l for l in lines if "DDS-Security" in l), None),
              "log_lines": len(lines)}
    if code != 0 or m is None:
        report["log_head"], report["log_tail"] = lines[:10], lines[-20:]
    return report


def play(binary, bag, env):
    p = subprocess.run([binary, "play", bag, "--rate", "250", "--wait", "6"], env=env, capture_output=True, text=True, timeout=120)
    return {"exit": p.returncode, "output": (p.stdout + p.stderr).strip().splitlines()[-1:]}


class Rclpy:
    """An unsecured rclpy participant: publishes camera frames and counts the node's outputs."""

    def __init__(self, frames):
        import rclpy
        from rclpy.qos import QoSProfile
        from sensor_msgs.msg import CompressedImage, Image
        from smoke_seg_msgs.msg import SmokeAlert

        self.rclpy = rclpy
        rclpy.init()
        self.node = rclpy.create_node("intruder")
        self.pub = self.node.create_publisher(CompressedImage, CAMERA, QoSProfile(depth=10))
        self.seen = {"mask": 0, "alert": 0}
        self.node.create_subscription(Image, "/smoke_seg_node/mask", lambda m: self.count("mask"), QoSProfile(depth=10))
        self.node.create_subscription(SmokeAlert, "/smoke_seg_node/alert", lambda m: self.count("alert"), QoSProfile(depth=10))
        self.frames = frames

    def count(self, what):
        self.seen[what] += 1

    def spin(self, seconds, publish=False):
        """Spins for `seconds`, publishing a frame every 0.1 s when `publish`; returns frames sent."""
        sent, t_end, next_pub = 0, time.time() + seconds, 0.0
        while time.time() < t_end:
            if publish and time.time() >= next_pub:
                self.pub.publish(self.frames[sent % len(self.frames)])
                sent += 1
                next_pub = time.time() + 0.1
            self.rclpy.spin_once(self.node, timeout_sec=0.02)
        return sent

    def close(self):
        self.node.destroy_node()
        self.rclpy.shutdown()


def scenario(name, a, node_bin, node_env, body):
    log = os.path.join(a.log_dir, f"{name}_node.log")
    node = start([node_bin, "--ros-args"] + NODE_ARGS, node_env, log)
    time.sleep(3)
    try:
        peers = body()
    finally:
        time.sleep(2)
        result = stop(node, log)
    result.update(peers)
    return result


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--node", required=True, help="smoke_seg_node built with --features security")
    ap.add_argument("--play", required=True, help="smoke_seg built with --features security")
    ap.add_argument("--plain-node", required=True, help="smoke_seg_node without the feature")
    ap.add_argument("--plain-play", required=True, help="smoke_seg without the feature")
    ap.add_argument("--keystore", required=True)
    ap.add_argument("--bag", required=True)
    ap.add_argument("--log-dir", required=True)
    a = ap.parse_args()
    setup_loopback()
    use_fastdds()
    frames = [raw for topic, _t, raw in bag_messages(a.bag, 20) if topic == CAMERA]
    peer = Rclpy(frames)
    node_env = secured(a.keystore)
    report = {}

    def secured_play_while_watching():
        r = {"play": play(a.play, a.bag, secured(a.keystore, "/smoke_seg_play"))}
        peer.spin(2)
        r["rclpy_saw"] = dict(peer.seen)
        return r

    report["secured_play"] = scenario("secured_play", a, a.node, node_env, secured_play_while_watching)

    def intruders():
        r = {"plain_play": play(a.plain_play, a.bag, plain())}
        r["rclpy_sent"] = peer.spin(6, publish=True)
        return r

    report["unsecured_injection"] = scenario("unsecured_injection", a, a.node, node_env, intruders)
    report["forbidden_publisher"] = scenario(
        "forbidden_publisher", a, a.node, node_env, lambda: {"play": play(a.play, a.bag, secured(a.keystore, "/intruder"))}
    )
    # the same injection with security off everywhere: it gets in
    report["control_unsecured_node"] = scenario("control_unsecured_node", a, a.plain_node, plain(), intruders)
    peer.close()
    print(json.dumps(report))


if __name__ == "__main__":
    main()
