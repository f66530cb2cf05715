"""Helpers shared by the ROS 2 peers, which run inside a private network namespace
(`unshare -n`): bring up loopback with multicast so DDS discovery works (and nothing can leave the
machine), choose Fast DDS with its large-image profile, read a bag's messages, and start and stop
the node under test."""
import contextlib
import json
import os
import signal
import subprocess
from pathlib import Path


def setup_loopback():
    for cmd in (
        ["ip", "link", "set", "lo", "up"],
        ["ip", "link", "set", "lo", "multicast", "on"],
        ["ip", "route", "add", "224.0.0.0/4", "dev", "lo"],
    ):
        subprocess.run(cmd, check=True)
    links = subprocess.run(["ip", "-o", "link"], check=True, capture_output=True, text=True).stdout
    names = [l.split(":")[1].strip() for l in links.splitlines()]
    if names != ["lo"]:
        raise SystemExit(f"refusing to run DDS: the namespace has interfaces {names}, expected only lo")


def start_process(argv, log_path, own_group=False):
    """Starts `argv` with its output to `log_path`; `own_group`: in a process group of its own,
    which `stop_node` signals whole, as a terminal's Ctrl-C does (`ros2 run` leaves the SIGINT to
    the node, which shares its group)."""
    log = open(log_path, "w")
    proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, start_new_session=own_group)
    proc.log_file = log
    proc.own_group = own_group
    return proc


def start_node(node, ros_args, log_path):
    """Starts the node binary with `--ros-args` + `ros_args` (a string), output to `log_path`."""
    return start_process([node, "--ros-args"] + ros_args.split(), log_path)


def stop_node(proc, timeout=15):
    """SIGINT, as an operator's Ctrl-C; returns the exit code, or "killed" if it did not stop."""
    if getattr(proc, "own_group", False):
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)
    try:
        code = proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        code = "killed"
    proc.log_file.close()
    return code


@contextlib.contextmanager
def node_under_test(a, report):
    """The node binary `a.node` started with `a.node_args` (its log in `a.log`) for the body of a
    `with`; stopped on the way out, however it ends, with its exit code in `report["node_exit"]`;
    the report printed as JSON when the body ended normally."""
    node = start_node(a.node, a.node_args, a.log)
    try:
        yield node
    finally:
        report["node_exit"] = stop_node(node)
    print(json.dumps(report))


def use_fastdds():
    """rclpy on Fast DDS (the Jazzy default) with the 4 MiB receive-buffer profile it needs for
    large images from RustDDS. Call before importing rclpy."""
    os.environ["RMW_IMPLEMENTATION"] = "rmw_fastrtps_cpp"
    os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(Path(__file__).with_name("fastdds_profile.xml"))


def bag_messages(bag, limit):
    """The first `limit` messages of a rosbag2 bag as (topic, type, raw CDR bytes), read by rosbags."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out = []
    with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, _ts, raw in reader.messages():
            out.append((conn.topic, conn.msgtype, bytes(raw)))
            if len(out) >= limit:
                break
    return out


def node_peer_args(doc):
    """The command line every node peer takes: the node binary, its extra ROS arguments, the bag
    of frames to send and the node's log file."""
    import argparse

    ap = argparse.ArgumentParser(description=doc)
    ap.add_argument("--node", required=True, help="smoke_seg_node binary")
    ap.add_argument("--node-args", default="", help="extra ROS arguments for the node")
    ap.add_argument("--bag", required=True)
    ap.add_argument("--log", required=True)
    return ap


def spin_until(peer, done, timeout):
    """Spins the rclpy node `peer` until `done()` or `timeout` seconds; returns `done()`."""
    import time

    import rclpy

    end = time.time() + timeout
    while not done() and time.time() < end:
        rclpy.spin_once(peer, timeout_sec=0.05)
    return done()
