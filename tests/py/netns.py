"""Helpers for peers that run inside a private network namespace (`unshare -n`): bring up
loopback with multicast so DDS discovery works, and nothing can leave the machine."""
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
