"""What a user would otherwise use: RotorPy (PyPI `rotorpy`) flying a comparable figure-eight.

Prints the real-time factor of a 10 s RotorPy flight (its Crazyflie model with the SE(3)
controller, 100 Hz) beside slflc's 60 s SL-FLC flight (600 Hz RK4 physics, 300 Hz attitude loop,
240 Hz motion capture). Needs `pip install rotorpy`; not part of the test suite.

    python bench/compare_rotorpy.py
"""

import json
import time

import numpy as np


def rotorpy_realtime_factor(seconds: float = 10.0) -> float:
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.environments import Environment
    from rotorpy.trajectories.lissajous_traj import TwoDLissajous
    from rotorpy.vehicles.crazyflie_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    env = Environment(vehicle=Multirotor(quad_params), controller=SE3Control(quad_params),
                      trajectory=TwoDLissajous(A=1.3, B=0.65, a=1, b=2, height=1.5), sim_rate=100)
    env.vehicle.initial_state = {"x": np.array([0.0, 0.0, 1.5]), "v": np.zeros(3),
                                 "q": np.array([0.0, 0.0, 0.0, 1.0]), "w": np.zeros(3),
                                 "wind": np.zeros(3), "rotor_speeds": np.ones(4) * 1788.53}
    start = time.perf_counter()
    env.run(t_final=seconds, use_mocap=False, terminate=False, plot=False, animate_bool=False,
            verbose=False)
    return seconds / (time.perf_counter() - start)


if __name__ == "__main__":
    from slflc.cli import bench
    from slflc.report.summary import machine

    print(json.dumps({
        "rotorpy_realtime_factor": rotorpy_realtime_factor(),
        "slflc_flight_realtime_factor": bench.flight_realtime_factor(),
        "machine": machine(),
    }))
