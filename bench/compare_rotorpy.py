"""What a user would otherwise use: RotorPy (PyPI `rotorpy`) flying a comparable figure-eight.

Prints the real-time factor of a 10 s RotorPy flight (its Crazyflie model with the SE(3)
controller, 100 Hz) beside slflc's 60 s SL-FLC flight (600 Hz RK4 physics, 300 Hz attitude loop,
240 Hz motion capture). Needs `pip install rotorpy`; not part of the test suite.

    python bench/compare_rotorpy.py
"""

import json

from slflc.cli.bench import rotorpy_realtime_factor  # one measurement, the one `slflc bench --peers` makes


if __name__ == "__main__":
    from slflc.cli import bench
    from slflc.report.summary import machine

    print(json.dumps({
        "rotorpy_realtime_factor": rotorpy_realtime_factor(),
        "slflc_flight_realtime_factor": bench.flight_realtime_factor(),
        "machine": machine(),
    }))
