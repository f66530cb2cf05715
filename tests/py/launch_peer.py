"""Expands a YAML launch file as `ros2 launch` does for what this project's file uses (`arg` with
defaults, `$(var NAME)`, `$(dirname)`, `executable` with `cmd` and `env`; ros2launch itself is not
on PyPI), runs the command it describes, waits until the node says it is running, stops it with
SIGINT as `ros2 launch` does on Ctrl-C, and prints a JSON report with the command, the exit code
and the log.

Run inside a private network namespace: `unshare -n python launch_peer.py ...`.
"""
import argparse
import json
import os
import re
import shlex
import subprocess
import time
from pathlib import Path

import yaml

from peers import setup_loopback, stop_node

SUBST = re.compile(r"\$\((\w+)\s*([^)]*)\)")


def expand(text, values, dirname):
    def one(m):
        kind, arg = m.group(1), m.group(2).strip()
        if kind == "var":
            if arg not in values:
                raise SystemExit(f"$(var {arg}): no such launch argument")
            return values[arg]
        if kind == "dirname":
            return dirname
        raise SystemExit(f"unsupported substitution $({kind} ...)")

    return SUBST.sub(one, text)


def describe(launch_file, given):
    """The (argv, env) the launch file's one executable runs with the given arguments."""
    doc = yaml.safe_load(Path(launch_file).read_text())
    dirname = str(Path(launch_file).resolve().parent)
    values, executables = {}, []
    for entry in doc["launch"]:
        if "arg" in entry:
            a = entry["arg"]
            values[a["name"]] = expand(str(a.get("default", "")), values, dirname)
        elif "executable" in entry:
            executables.append(entry["executable"])
    unknown = set(given) - set(values)
    if unknown:
        raise SystemExit(f"launch arguments {sorted(unknown)} are not declared by {launch_file}")
    values.update(given)
    if len(executables) != 1:
        raise SystemExit(f"expected one executable, found {len(executables)}")
    ex = executables[0]
    argv = shlex.split(expand(ex["cmd"], values, dirname))
    env = {e["name"]: expand(str(e["value"]), values, dirname) for e in ex.get("env", [])}
    return argv, env


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--launch", required=True)
    ap.add_argument("--bin-dir", required=True, help="folder holding smoke_seg_node (put first on PATH)")
    ap.add_argument("--arg", action="append", default=[], help="name:=value, as on the ros2 launch line")
    ap.add_argument("--log", required=True)
    ap.add_argument("--timeout", type=float, default=60.0)
    a = ap.parse_args()

    setup_loopback()
    given = dict(s.split(":=", 1) for s in a.arg)
    argv, env = describe(a.launch, given)
    full_env = dict(os.environ, **env)
    full_env["PATH"] = a.bin_dir + os.pathsep + full_env.get("PATH", "")
    log = open(a.log, "w")
    proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=full_env)
    proc.log_file = log
    running, end = False, time.time() + a.timeout
    while time.time() < end and proc.poll() is None:
        if " running " in Path(a.log).read_text():
            running = True
            break
        time.sleep(0.2)
    code = stop_node(proc) if proc.poll() is None else proc.returncode
    print(json.dumps({"argv": argv, "env": env, "running": running, "exit": code, "log": Path(a.log).read_text()}))


if __name__ == "__main__":
    main()
