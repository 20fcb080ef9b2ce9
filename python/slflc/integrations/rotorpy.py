"""The core's position controllers with RotorPy's controller interface.

RotorPy (``pip install slflc[rotorpy]``) calls a controller's ``update(t, state, flat_output)``
at its simulation rate and flies whatever it returns through the vehicle's control abstraction.
:class:`SlflcControl` runs one of the core's laws on each axis and the outer loop of eqs. 39-41
(``slflc.PositionController``, every number from the C++ core) and returns a collective thrust
and an attitude, so a RotorPy user swaps it in for ``SE3Control`` in one line::

    from rotorpy.vehicles.multirotor import Multirotor
    from rotorpy.vehicles.hummingbird_params import quad_params
    from slflc.integrations.rotorpy import SlflcControl

    vehicle = Multirotor(quad_params, control_abstraction="cmd_ctatt")
    controller = SlflcControl(quad_params, law="sl_flc")   # instead of SE3Control(quad_params)

The vehicle must fly the ``cmd_ctatt`` abstraction (collective thrust and attitude): RotorPy's
own attitude loop then turns the command into rotor speeds, as the autopilot does on a real
vehicle. The other keys RotorPy's controllers return (motor speeds, moments, rates) are NaN: a
vehicle left in another abstraction fails on them. A state that is not finite, faster than the
scenario's ``[flight] max_speed`` or a jump beyond it is refused as ``slflc fly`` refuses an
estimate: the last command is held and ``rejected`` counts it. The frames agree with slflc's (world z up, body x forward and z up); RotorPy's
quaternions are scalar-last (x, y, z, w).

Nothing here is a control law: the gains, learning and limits are the core's, configured from a
scenario's ``[controller]`` section (default: the paper's gains, eqs. 45-56, which are
accelerations and so carry over to any vehicle whose mass the outer loop is given).
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from slflc import _core
from slflc.core import estimates
from slflc.core.errors import InputError
from slflc.sim.position_controller import PositionController
from slflc.scenario import checks, configuration
from slflc.scenario.schema import Scenario

__all__ = ["SlflcControl", "euler_from_rotorpy_quaternion", "fly_circle"]


def euler_from_rotorpy_quaternion(q) -> np.ndarray:
    """(roll, pitch, yaw) in rad of RotorPy's scalar-last body-to-world quaternion, for
    R = Rz(yaw) Ry(pitch) Rx(roll): the core's conversion (``_core.euler_from_quaternion``) of
    the normalised quaternion; NaN for one of zero or non-finite norm (the core then rejects
    the step and holds its last command)."""
    x, y, z, w = (float(v) for v in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not n > 0.0 or not math.isfinite(n):
        return np.full(3, math.nan)
    return np.array(_core.euler_from_quaternion((w / n, x / n, y / n, z / n)))


class SlflcControl:
    """A RotorPy controller that flies one of the core's laws through eqs. 39-41.

    Parameters
    ----------
    quad_params : mapping
        RotorPy's vehicle parameters (``rotorpy.vehicles.*_params.quad_params``); only
        ``mass`` is used, as the outer loop's model mass.
    law : str, default 'sl_flc'
        One of the core's laws (``slflc._core.laws``).
    scenario : slflc.scenario.schema.Scenario, optional
        Its ``[controller]`` section gives each axis' gains, learning rates and limits and the
        tilt and thrust limits; default: ``Scenario()`` (the paper's gains).
    rate_hz : float, default 100
        The rate RotorPy calls :meth:`update` at (its ``sim_rate``); the first step's dt.

    Raises
    ------
    slflc.core.errors.InputError
        A law, mass or scenario the core refuses; the one-line message names the field.
    """

    def __init__(self, quad_params: Mapping[str, Any], law: str = "sl_flc", scenario=None,
                 rate_hz: float = 100.0) -> None:
        if not isinstance(quad_params, Mapping) or "mass" not in quad_params:
            raise InputError("quad_params: must be RotorPy's parameter dict with a 'mass' (kg)")
        scenario = Scenario() if scenario is None else scenario
        if not isinstance(scenario, Scenario):
            raise InputError(f"scenario: must be a slflc.scenario.schema.Scenario (got {type(scenario).__name__})")
        if not (isinstance(rate_hz, (int, float)) and 1.0 <= rate_hz <= 1e5):
            raise InputError(f"rate_hz: must be in [1, 1e5] Hz (got {rate_hz!r})")
        reason = checks.check_law(scenario, law) if isinstance(law, str) else None
        if reason is not None:
            raise InputError(reason)
        c = scenario.controller
        self.law = law
        self.position_controller = PositionController(
            law, *configuration.axis_params(scenario, law), mass=quad_params["mass"],
            tilt_max_deg=c.tilt_max_deg, thrust_min_ratio=c.thrust_min_ratio,
            thrust_max_ratio=c.thrust_max_ratio, body_rate_terms=c.body_rate_terms)
        self._dt0 = 1.0 / float(rate_hz)
        self._t_last: float | None = None
        self._max_speed = scenario.flight.max_speed
        self._accepted: tuple[float, np.ndarray] | None = None  # time and position last accepted
        self._last: dict | None = None
        #: states refused as implausible (as ``slflc fly`` refuses estimates): the last command held
        self.rejected = 0

    def update(self, t: float, state: Mapping[str, Any], flat_output: Mapping[str, Any]) -> dict:
        """One step: RotorPy's state (x, v, q scalar-last, w) and flat output (x, x_dot,
        x_ddot, yaw) in; ``cmd_thrust`` (N) and ``cmd_q`` (scalar-last) out, with the axes'
        acceleration commands as ``cmd_acc`` and the rest of RotorPy's keys as NaN."""
        t = float(t)
        dt = self._dt0 if self._t_last is None else t - self._t_last
        self._t_last = t
        position = np.asarray(state["x"], float)
        gap = 0.0 if self._accepted is None else max(dt, t - self._accepted[0])
        if self._last is not None and not estimates.plausible(
                position, np.asarray(state["v"], float),
                None if self._accepted is None else self._accepted[1], gap, self._max_speed):
            self.rejected += 1
            return dict(self._last)
        if self._last is not None or np.isfinite(position).all():
            self._accepted = (t, position.copy())
        cmd = self.position_controller.update(
            np.asarray(state["x"], float), np.asarray(state["v"], float),
            euler_from_rotorpy_quaternion(state["q"]), np.asarray(flat_output["x"], float),
            np.asarray(flat_output["x_dot"], float), np.asarray(flat_output["x_ddot"], float),
            rates=np.asarray(state["w"], float), reference_yaw=float(flat_output.get("yaw", 0.0)),
            dt=dt)
        w, x, y, z = cmd.quaternion
        unset = np.full(3, math.nan)
        self._last = {
            "cmd_thrust": cmd.thrust,
            "cmd_q": np.array([x, y, z, w]),
            "cmd_acc": np.array(cmd.acceleration_command),
            "cmd_moment": unset, "cmd_w": unset, "cmd_v": unset,
            "cmd_motor_speeds": np.full(4, math.nan), "cmd_motor_thrusts": np.full(4, math.nan),
        }
        return dict(self._last)

    @property
    def gains(self) -> np.ndarray:
        """(k1, k2) per axis now, shape (2, 3)."""
        return self.position_controller.gains

    @property
    def disturbance_estimates(self) -> np.ndarray:
        """d_hat per axis now (m/s^2)."""
        return self.position_controller.disturbance_estimates


def fly_circle(controller, quad_params=None, duration: float = 20.0, wind=(2.0, 1.0, 0.0),
               radius: float = 1.0, period: float = 5.0, height: float = 1.0,
               settle: float = 5.0) -> dict:
    """Fly RotorPy's vehicle around a horizontal circle in RotorPy's constant wind.

    Parameters
    ----------
    controller : object
        Any RotorPy controller: :class:`SlflcControl`, or RotorPy's ``SE3Control``.
    quad_params : mapping, optional
        RotorPy's vehicle; default its Hummingbird (``rotorpy.vehicles.hummingbird_params``).
    duration, settle : float
        Flight time (s) and the initial part left out of the errors (s).
    wind : sequence of 3 floats
        RotorPy's ``ConstantWind`` (m/s, world).
    radius, period, height : float
        The circle (RotorPy's ``ThreeDCircularTraj``): radius (m), lap time (s), height (m).

    Returns
    -------
    dict
        ``mean_euclidean_error`` and ``mean_abs_z_error`` (m) after ``settle``,
        ``max_euclidean_error`` (m), ``finite`` (every state finite), ``wall_time`` (s).
    """
    import time

    from rotorpy.environments import Environment
    from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
    from rotorpy.vehicles.multirotor import Multirotor
    from rotorpy.wind.default_winds import ConstantWind

    if quad_params is None:
        from rotorpy.vehicles.hummingbird_params import quad_params
    f = 1.0 / period
    trajectory = ThreeDCircularTraj(center=np.array([0.0, 0.0, height]),
                                    radius=np.array([radius, radius, 0.0]),
                                    freq=np.array([f, f, 0.0]))
    vehicle = Multirotor(quad_params, control_abstraction="cmd_ctatt")
    hover = math.sqrt(quad_params["mass"] * 9.81 / quad_params["num_rotors"] / quad_params["k_eta"])
    vehicle.initial_state = {"x": trajectory.update(0.0)["x"], "v": np.zeros(3),
                             "q": np.array([0.0, 0.0, 0.0, 1.0]), "w": np.zeros(3),
                             "wind": np.zeros(3),
                             "rotor_speeds": np.full(quad_params["num_rotors"], hover)}
    env = Environment(vehicle=vehicle, controller=controller, trajectory=trajectory,
                      wind_profile=ConstantWind(*wind), sim_rate=100)
    start = time.perf_counter()
    result = env.run(t_final=duration, use_mocap=False, terminate=False, plot=False,
                     animate_bool=False, verbose=False)
    wall = time.perf_counter() - start
    x, xr, t = result["state"]["x"], result["flat"]["x"], result["time"]
    e = np.linalg.norm(x - xr, axis=1)
    after = t >= settle
    return {"mean_euclidean_error": float(e[after].mean()),
            "mean_abs_z_error": float(np.abs(x[after, 2] - xr[after, 2]).mean()),
            "max_euclidean_error": float(e[after].max()),
            "finite": bool(np.isfinite(x).all()), "wall_time": wall}
