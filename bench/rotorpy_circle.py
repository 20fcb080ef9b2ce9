"""The core's laws flying inside RotorPy beside RotorPy's own SE3Control.

RotorPy's Hummingbird (`rotorpy.vehicles.hummingbird_params`) flies a 1 m circle (5 s laps,
1 m high) in RotorPy's ConstantWind of (2, 1, 0) m/s for 30 s at 100 Hz, every controller
through the same `cmd_ctatt` abstraction (RotorPy's attitude loop); errors after the first 5 s.
Needs `pip install slflc[rotorpy]`.

    python bench/rotorpy_circle.py [--duration 30]
"""

import argparse
import json

from rotorpy.controllers.quadrotor_control import SE3Control
from rotorpy.vehicles.hummingbird_params import quad_params

from slflc import _core
from slflc.report.summary import machine
from slflc.integrations.rotorpy import SlflcControl, fly_circle

if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--duration", type=float, default=30.0)
    duration = parser.parse_args().duration
    rows = {"SE3Control": fly_circle(SE3Control(quad_params), duration=duration)}
    for law, info in _core.laws.items():
        rows[info["label"]] = fly_circle(SlflcControl(quad_params, law), duration=duration)
    print("| controller | mean Euclidean (m) | mean abs z (m) | max Euclidean (m) |")
    print("| --- | --- | --- | --- |")
    for name, r in rows.items():
        print(f"| {name} | {r['mean_euclidean_error']:.4f} | "
              f"{r['mean_abs_z_error']:.4f} | {r['max_euclidean_error']:.4f} |")
    print(json.dumps({"machine": machine(), "duration_s": duration}))
