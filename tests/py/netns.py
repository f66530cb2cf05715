"""Helpers for peers that run inside a private network namespace (`unshare -n`): bring up
loopback with multicast so DDS discovery works (and nothing can leave the machine), and start
and stop the node under test."""
import signal
import subprocess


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


def start_node(node, ros_args, log_path):
    """Starts the node binary with `--ros-args` + `ros_args` (a string), output to `log_path`."""
    log = open(log_path, "w")
    proc = subprocess.Popen([node, "--ros-args"] + ros_args.split(), stdout=log, stderr=subprocess.STDOUT)
    proc.log_file = log
    return proc


def stop_node(proc, timeout=15):
    """SIGINT, as an operator's Ctrl-C; returns the exit code, or "killed" if it did not stop."""
    proc.send_signal(signal.SIGINT)
    try:
        code = proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        code = "killed"
    proc.log_file.close()
    return code
