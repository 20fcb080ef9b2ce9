"""The offboard runtime's loop in real time against `slflc sitl`: idle, beside CPU-bound
processes, or under a flood of datagrams spoofed from the autopilot's own address (needs root
for the raw socket).

    python bench/runtime_loop.py --seconds 60 [--cpu-load 2] [--flood 50000] [--runs 5]
                                 [--priority high] [--ros2]

Each run flies the 8-shape for --seconds and prints one row: the loop's period, jitter,
overruns, skipped, held and caught-up cycles, the largest compute time, and the largest commanded
tilt beside the in-process flight's (the same scenario and law through `slflc simulate`'s
closed loop), with the load average while it flew. With --ros2, `slflc ros2 fly --bag` against
`slflc sitl --ros2` (discovery on the loopback only), and also the latency: for each attitude
set-point the node published, how long before it the newest vehicle_odometry had arrived (both
times from the node's bag), median and 99th percentile.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import re
import socket
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np

from slflc.scenario import load_scenario
from slflc.sim import flight
from slflc.vehicle import fault_injection
from slflc.vehicle.flight_log import read_log, timing_summary


def burn() -> None:  # a CPU-bound process
    x = 0
    while True:
        x += 1


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def ros2_latency(bag) -> dict:
    """Per attitude set-point, its time after the newest odometry received before it (s)."""
    from slflc.integrations.ros2.bag import read_messages

    odometry, setpoints = [], []
    for topic, t, _ in read_messages(bag):
        if topic.endswith("/vehicle_odometry"):
            odometry.append(t)
        elif topic.endswith("/vehicle_attitude_setpoint"):
            setpoints.append(t)
    odometry, setpoints = np.array(odometry), np.array(setpoints)
    k = np.searchsorted(odometry, setpoints, side="right") - 1
    age = setpoints[k >= 0] - odometry[k[k >= 0]]
    return {"latency_median_s": float(np.median(age)), "latency_p99_s": float(np.percentile(age, 99))}


def one_ros2_flight(scenario: Path, tmp: Path, a, name: str) -> dict:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    run = [sys.executable, "-m", "slflc.cli"]
    sitl = subprocess.Popen(run + ["sitl", str(scenario), "--ros2"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.STDOUT, env=env)
    log, bag = tmp / f"{name}.csv", tmp / f"{name}.bag"
    fly = subprocess.run(run + ["ros2", "fly", str(scenario), "--log", str(log), "--bag", str(bag),
                                "--priority", a.priority], capture_output=True, text=True, env=env)
    sitl.terminate()
    sitl.wait()
    summary = timing_summary(read_log(log)) if log.exists() else {}
    if bag.exists() and summary:
        summary.update(ros2_latency(bag))
    lines = fly.stdout.splitlines()
    summary["status"] = next((l.split(";")[0] for l in reversed(lines) if "; log:" in l), "?").strip()
    summary["load"] = os.getloadavg()[0]
    return summary


def one_flight(scenario: Path, tmp: Path, a, name: str) -> dict:
    if a.ros2:
        return one_ros2_flight(scenario, tmp, a, name)
    port = free_port()
    run = [sys.executable, "-m", "slflc.cli"]
    sitl = subprocess.Popen(run + ["sitl", str(scenario), "--connection", f"udpout:127.0.0.1:{port}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    log = tmp / f"{name}.csv"
    fly = subprocess.Popen(run + ["fly", str(scenario), "--connection", f"udpin:127.0.0.1:{port}",
                                  "--log", str(log), "--priority", a.priority],
                           stdout=subprocess.PIPE, text=True)
    lines = []
    for line in fly.stdout:
        lines.append(line)
        found = re.search(r"at 127\.0\.0\.1:(\d+)", line)
        if found and a.flood > 0:
            source = ("127.0.0.1", int(found.group(1)))
            threading.Thread(target=fault_injection.flood, daemon=True,
                             args=(source, ("127.0.0.1", port), a.flood, a.seconds + 1.0, a.kind)).start()
    fly.wait()
    sitl.terminate()
    sitl.wait()
    summary = timing_summary(read_log(log)) if log.exists() else {}
    summary["status"] = next((l.split(";")[0] for l in reversed(lines) if "; log:" in l), "?").strip()
    summary["load"] = os.getloadavg()[0]
    return summary


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--cpu-load", type=int, default=0, help="CPU-bound processes beside it")
    ap.add_argument("--flood", type=float, default=0.0, help="datagrams per second (0: none)")
    ap.add_argument("--kind", default="mixed", choices=["garbage", "foreign", "mixed"])
    ap.add_argument("--priority", default="high", choices=["normal", "high", "realtime"])
    ap.add_argument("--ros2", action="store_true", help="over PX4's ROS 2 topics (slflc[ros2])")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    scenario = tmp / "eight.toml"
    scenario.write_text(f'name = "eight"\nduration = {a.seconds}\n[trajectory]\nkind = "figure_eight"\n')
    local = flight.simulate(load_scenario(scenario), "sl_flc")
    in_process = float(np.degrees(np.arccos(np.cos(local.inputs[0]) * np.cos(local.inputs[1])).max()))
    burners = [multiprocessing.Process(target=burn, daemon=True) for _ in range(a.cpu_load)]
    for b in burners:
        b.start()
    try:
        print(f"{os.cpu_count()} cores, {a.cpu_load} CPU-bound processes beside it, flood "
              f"{a.flood:g}/s, priority {a.priority}; in-process max tilt {in_process:.2f} deg")
        print("run  load  period_ms  jitter_std_ms  max_jitter_ms  overruns  skipped  held  "
              "max_compute_ms  max_tilt_deg  ratio  " + ("latency_ms(median,p99)  " if a.ros2 else "")
              + "status")
        for i in range(a.runs):
            s = one_flight(scenario, tmp, a, f"run{i}")
            if "mean_period_s" not in s:
                print(f"{i + 1:3d}  {s['load']:4.1f}  no offboard cycle: {s['status']}")
                continue
            print(f"{i + 1:3d}  {s['load']:4.1f}  {1e3 * s['mean_period_s']:9.3f}  "
                  f"{1e3 * s['jitter_std_s']:13.3f}  {1e3 * s['max_abs_jitter_s']:13.2f}  "
                  f"{s['overruns']:8d}  {s['skipped']:7d}  {s['held']:4d}  "
                  f"{1e3 * s['max_compute_time_s']:14.2f}  {s['max_tilt_cmd_deg']:12.2f}  "
                  f"{s['max_tilt_cmd_deg'] / in_process:5.2f}  "
                  + (f"{1e3 * s['latency_median_s']:.2f}, {1e3 * s['latency_p99_s']:.2f}  "
                     if "latency_median_s" in s else "") + s["status"])
    finally:
        for b in burners:
            b.terminate()


if __name__ == "__main__":
    main()
