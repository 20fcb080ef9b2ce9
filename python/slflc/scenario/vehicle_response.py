"""How the simulated vehicle realises a commanded acceleration, identified from the vehicle itself.

The sampled-loop analysis (:mod:`slflc.scenario.stability`) needs a model of what lies between
the virtual control v an axis commands and the acceleration the controller then measures: the
attitude loop, the rotors, the set-point link, motion capture's latency and velocity filter, and
drag. Rather than summing time constants, each axis' response is measured on the simulated
vehicle of the scenario (the core's ``SimulatedVehicle`` under the core's outer loop, eqs.
39-41): from a hover, a step of ``STEP`` m/s^2 in the feed-forward of one axis, with the position
and velocity errors held at zero so that v is exactly the step; the measured velocity (as the
controller sees it) minus that of an unexcited hover is fitted by

    V(s) / v(s) = e^{-L s} wn^2 / (s^2 + 2 zeta wn s + wn^2) / (s + c)

(a delay L, a second-order lag and drag c). Noise, disturbances and sensor faults are switched off
for the identification; the delays, lags, rates and the vehicle's parameters are the scenario's.
The result is cached per vehicle configuration, so that refusing a scenario stays fast.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from slflc import _core
from slflc.scenario import configuration
from slflc.scenario.schema import Scenario

#: the identification's step in the commanded acceleration (m/s^2) and its length (s)
STEP = 0.3
DURATION = 2.0
#: how far (m) the unexcited hover may stray in DURATION for the identification to stand
HOVER_TOLERANCE = 0.5
#: the [unmodelled] keys that add noise (the identification switches them off, and the sampled
#: loop cannot see their effect: :func:`slflc.scenario.stability.flown_refusal` flies them)
UNMODELLED_NOISE = ("velocity_noise", "gyro_vibration", "level_wander", "dropout_rate",
                    "setpoint_jitter")
#: the [sensors] keys that add noise (the identification switches them off too)
SENSOR_NOISE = ("position_noise", "attitude_noise", "gyro_noise", "fault_probability",
                "accelerometer_noise")
#: the fit's bounds: delay (s), natural frequency (rad/s), damping, drag (1/s)
BOUNDS = ((0.0, 1.0, 0.1, 1e-3), (0.3, 300.0, 5.0, 5.0))


@dataclass(frozen=True)
class AccelerationResponse:
    """One axis' response from the commanded to the measured acceleration (see the module)."""

    delay_s: float
    natural_frequency: float  # rad/s
    damping: float
    drag: float               # 1/s
    fit_rms: float            # m/s per m/s^2 of step: the fit's residual on the velocity

    @property
    def equivalent_lag_s(self) -> float:
        """The first-order equivalent: delay plus the second-order lag's 2 zeta / wn."""
        return self.delay_s + 2.0 * self.damping / self.natural_frequency

    def as_dict(self) -> dict:
        return {**asdict(self), "equivalent_lag_s": self.equivalent_lag_s}

    def plant(self, dt: float):
        """The axis' plant sampled at ``dt`` (zero-order hold of v and d, the delay exact):
        ``(A, B, C, D)`` with inputs (v, d) and outputs (x1, x2), as
        :func:`slflc.scenario.stability.closed_loop_matrix` takes it. The continuous states are
        the second-order lag's (u, u'), x2 and x1, with x2' = u - c x2 + d; the delayed v is held
        in a line of past commands."""
        return _sampled_plant(self, dt)


@lru_cache(maxsize=256)
def _sampled_plant(response: AccelerationResponse, dt: float):
    from scipy.linalg import expm

    wn, z, c = response.natural_frequency, response.damping, response.drag
    A = np.array([[0.0, 1.0, 0.0, 0.0], [-wn * wn, -2.0 * z * wn, 0.0, 0.0],
                  [1.0, 0.0, -c, 0.0], [0.0, 0.0, 1.0, 0.0]])
    bv = np.array([0.0, wn * wn, 0.0, 0.0])
    bd = np.array([0.0, 0.0, 1.0, 0.0])

    def held(tau):
        """(e^{A tau}, integral_0^tau e^{A s} ds) from one exponential."""
        M = np.zeros((8, 8))
        M[:4, :4], M[:4, 4:] = A * tau, np.eye(4) * tau
        E = expm(M)
        return E[:4, :4], E[:4, 4:]

    phi, integral = held(dt)
    m = int(math.floor(response.delay_s / dt + 1e-9))
    f = response.delay_s - m * dt  # v_{k-m} acts over [k dt + f, (k + 1) dt), v_{k-m-1} before
    phi_late, integral_late = held(dt - f)
    _, integral_early = held(f)
    gamma_now = integral_late @ bv
    gamma_before = phi_late @ integral_early @ bv
    lines = m + 1  # past commands v_{k-1} ... v_{k-m-1}
    n = 4 + lines
    Ad, Bd, Cd = np.zeros((n, n)), np.zeros((n, 2)), np.zeros((2, n))
    Ad[:4, :4] = phi
    if m == 0:
        Bd[:4, 0] = gamma_now
    else:
        Ad[:4, 4 + m - 1] = gamma_now
    Ad[:4, 4 + m] = gamma_before
    Bd[4, 0] = 1.0
    for j in range(1, lines):
        Ad[4 + j, 4 + j - 1] = 1.0
    Bd[:4, 1] = integral @ bd
    Cd[0, 3], Cd[1, 2] = 1.0, 1.0
    return Ad, Bd, Cd, np.zeros((2, 2))


def step_velocity(t: np.ndarray, delay: float, wn: float, zeta: float, drag: float) -> np.ndarray:
    """The model's velocity after a unit step of v at t = 0 (closed form, by partial fractions)."""
    root = np.sqrt(complex(zeta * zeta - 1.0))
    poles = np.array([-wn * (zeta - root), -wn * (zeta + root), -drag], dtype=complex)
    # separate coincident poles by a hair: the closed form needs distinct ones
    for i in range(3):
        for j in range(i):
            if abs(poles[i] - poles[j]) < 1e-6 * wn:
                poles[i] += 1e-6 * wn
    s = np.maximum(np.asarray(t, dtype=float) - delay, 0.0)[:, None]
    residues = np.array([wn * wn / np.prod([poles[i] - poles[j] for j in range(3) if j != i])
                         for i in range(3)])
    return np.real(np.sum(residues * np.expm1(poles * s) / poles, axis=1))


def fit_response(t: np.ndarray, velocity: np.ndarray) -> AccelerationResponse:
    """The delay, second-order lag and drag whose step response fits ``velocity`` (per unit
    step) best in least squares, from two starts (a horizontal and a vertical guess)."""
    from scipy.optimize import least_squares

    best = None
    for guess in ((0.05, 15.0, 0.8, 0.1), (0.01, 60.0, 1.5, 0.1)):
        r = least_squares(lambda p: step_velocity(t, *p) - velocity, x0=guess, bounds=BOUNDS,
                          x_scale=(0.05, 10.0, 0.5, 0.1))
        if best is None or r.cost < best.cost:
            best = r
    delay, wn, zeta, drag = (float(v) for v in best.x)
    return AccelerationResponse(delay, wn, zeta, drag, float(np.sqrt(np.mean(best.fun ** 2))))


def identification_scenario(scenario: Scenario) -> Scenario:
    """The scenario's vehicle as the identification flies it: without noise, disturbances or
    sensor faults, hovering at the trajectory's centre, trimmed by FLC's offsets d_hat(0)."""
    d = scenario.model_dump()
    d["sensors"].update(dict.fromkeys(SENSOR_NOISE, 0.0))
    d["unmodelled"].update(dict.fromkeys(UNMODELLED_NOISE, 0.0))
    d["disturbances"] = {}
    d["controllers"] = ["flc"]
    d["vehicle_model"] = "ideal"  # the [unmodelled] table above is complete
    return Scenario.model_validate(d)


def _hover_velocities(scenario: Scenario, axis: int | None) -> np.ndarray | None:
    """The measured velocity on every axis at each controller step, hovering with a step of
    STEP m/s^2 in the commanded acceleration of ``axis`` (None: no step); None when the vehicle
    cannot fly it (the flight ends, or without a step it strays HOVER_TOLERANCE from the hover)."""
    cfg = configuration.flight_config(scenario, "flc")
    vehicle = _core.SimulatedVehicle(cfg)
    center = np.array(scenario.trajectory.center, dtype=float)
    vehicle.place_at_rest(*center)
    controller = _core.PositionController(configuration.position_controller_params(scenario),
                                          *configuration.axis_params(scenario, "flc"))
    dt = 1.0 / scenario.position_hz
    step = tuple(STEP if i == axis else 0.0 for i in range(3))
    reference = _core.PositionReference()
    rows = []
    for _ in range(int(round(DURATION / dt))):
        estimate = vehicle.estimate()
        # no error: v = k e + r'' is the feed-forward r'' alone (eq. 4)
        reference.position, reference.velocity, reference.acceleration = (
            estimate.position, estimate.velocity, step)
        rows.append(estimate.velocity)
        if not vehicle.advance(controller.update(estimate, reference, dt), dt):
            return None
    if axis is None and np.linalg.norm(np.array(vehicle.position) - center) > HOVER_TOLERANCE:
        return None
    return np.array(rows)


#: what the response depends on: the vehicle, what it leaves unmodelled, its sensors, the rates,
#: the outer loop's model and limits, and the offsets that trim its hover (FLC's d_hat(0), eq.
#: 51); the gains do not enter, the errors being held at zero
_DEPENDS_ON = ("vehicle", "unmodelled", "sensors", "physics_hz", "attitude_hz", "position_hz",
               "vehicle_model")
_OUTER_LOOP = ("mass", "tilt_max_deg", "thrust_max_ratio", "thrust_min_ratio", "body_rate_terms",
               "disturbance_estimate_initial")


@lru_cache(maxsize=64)
def _identified(key: str) -> tuple[AccelerationResponse | float, ...]:
    s = Scenario.model_validate(json.loads(key))
    hover = _hover_velocities(s, None)
    steps = [_hover_velocities(s, axis) for axis in range(3)] if hover is not None else [None]
    if any(v is None for v in steps):
        # a vehicle that cannot hover has no response about a hover: the sum of its chain's
        # time constants (slflc/sim/flight.hpp) stands in
        return tuple(_core.acceleration_response_time_constants(configuration.flight_config(s, "flc")))
    t = np.arange(hover.shape[0]) / s.position_hz
    return tuple(fit_response(t, (v[:, axis] - hover[:, axis]) / STEP) for axis, v in enumerate(steps))


def acceleration_response(scenario: Scenario) -> tuple[AccelerationResponse | float, ...]:
    """Each axis' (x, y, z) response from the commanded to the measured acceleration, identified
    on the scenario's simulated vehicle (see the module); cached per vehicle configuration. For a
    vehicle that cannot hold the hover (rotors too weak, say), each axis' first-order lag: the
    sum of the time constants of its chain (``slflc._core.acceleration_response_time_constants``)."""
    s = identification_scenario(scenario)
    key = {k: v for k, v in s.model_dump().items() if k in _DEPENDS_ON}
    key["controller"] = {k: getattr(s.controller, k) for k in _OUTER_LOOP}
    key["trajectory"] = {"center": list(s.trajectory.center)}
    return _identified(json.dumps(key, sort_keys=True))
