"""Fly the simulated tricopter: a scenario and a law in, a response with the whole time series out.

The vehicle, the sensors and every control law are the C++ core's (``slflc._core``); this module
only translates a validated :class:`~slflc.scenario.schema.Scenario` into the core's structs.
"""

from __future__ import annotations

import math

import numpy as np

from slflc import _core
from slflc.sim.response import Response, ResponseSet
from slflc.scenario.schema import LAW_LABELS, Scenario
from slflc.core.errors import InputError
from slflc.core.parameters import copy_declared

GRAVITY = _core.standard_gravity
POSITION = ("x", "y", "z")
STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz")
INPUT_NAMES = ("roll_cmd", "pitch_cmd", "thrust_cmd")
GAIN_NAMES = ("k_x", "k_y", "k_z", "k_u", "k_v", "k_w")
DISTURBANCE_NAMES = ("d_hat_u", "d_hat_v", "d_hat_w")


def controller_settings(scenario: Scenario) -> _core.ControllerSettings:
    """The scenario's [controller] section as the core's struct."""
    return copy_declared(_core.ControllerSettings(), scenario.controller, "ControllerSettings")


def axis_params(scenario: Scenario, law: str) -> list:
    """The core's parameters of the three axes (x, y, z) for ``law``."""
    if law not in LAW_LABELS:
        raise InputError(f"controller: must be one of {', '.join(LAW_LABELS)} (got {law!r})")
    settings = controller_settings(scenario)
    return [_core.axis_params(settings, law, axis) for axis in range(3)]


def model_mass(scenario: Scenario) -> float:
    """The controller's model mass: [controller] mass, else the vehicle's (as the core chooses)."""
    return position_controller_params(scenario).mass


def position_controller_params(scenario: Scenario) -> _core.PositionControllerParams:
    """Eqs. 39-41's parameters: model mass, tilt and thrust limits."""
    return _core.position_controller_params(controller_settings(scenario), scenario.vehicle.mass)


def _controller_refusal(scenario: Scenario, law: str, sampled_check: bool) -> str | None:
    """Why the core would not fly [controller] with ``law`` (or, for SL-FLC with
    ``sampled_check``, why its sampled loop is unstable), naming the key; None if it would."""
    if law not in LAW_LABELS:
        return f"controller: must be one of {', '.join(LAW_LABELS)} (got {law!r})"
    reason = _core.check_controller(controller_settings(scenario), law)
    # pid_equivalent is SL-FLC with its gains frozen: the same sampled loop
    if reason is None and law in ("sl_flc", "pid_equivalent") and sampled_check:
        from slflc.scenario.stability import sampled_refusal

        reason = sampled_refusal(scenario, law)
    return reason


def _configured(scenario: Scenario, law: str) -> _core.PositionController:
    try:
        return _core.PositionController(position_controller_params(scenario), *axis_params(scenario, law))
    except ValueError as exc:
        raise InputError(f"{scenario.name}: {law}: {exc}") from None


def position_controller(scenario: Scenario, law: str, sampled_check: bool = True) -> _core.PositionController:
    """The core's outer loop for ``law`` configured from the scenario; a configuration the core
    refuses (or, for SL-FLC, whose sampled loop is unstable: slflc.scenario.stability.sampled_refusal) is
    an InputError naming the scenario's key."""
    reason = _controller_refusal(scenario, law, sampled_check)
    if reason is not None:
        raise InputError(f"{scenario.name}: {reason}")
    return _configured(scenario, law)


def trajectory_params(scenario: Scenario, offset=(0.0, 0.0, 0.0)) -> _core.TrajectoryParams:
    t = scenario.trajectory
    p = copy_declared(_core.TrajectoryParams(), t, "TrajectoryParams")
    p.kind = getattr(_core.TrajectoryKind, t.kind)
    p.center = tuple(c + o for c, o in zip(t.center, offset))
    return p


def reference_filter_params(scenario: Scenario) -> _core.ReferenceFilterParams:
    return copy_declared(_core.ReferenceFilterParams(), scenario.sensors, "ReferenceFilterParams")


def reference_generator(scenario: Scenario, offset=(0.0, 0.0, 0.0)) -> _core.ReferenceGenerator:
    """The trajectory through the footnote-2 filter, as the position controller follows it."""
    return _core.ReferenceGenerator(trajectory_params(scenario, offset),
                                    reference_filter_params(scenario))


def flight_config(scenario: Scenario, law: str, seed: int | None = None) -> _core.FlightConfig:
    """Translate a scenario into the core's FlightConfig for one law."""
    s = scenario
    cfg = copy_declared(_core.FlightConfig(), s, "FlightConfig")
    cfg.seed = s.seed if seed is None else seed
    cfg.vehicle = copy_declared(_core.TricopterParams(), s.vehicle, "TricopterParams")
    cfg.vehicle.airframe = getattr(_core.Airframe, s.vehicle.airframe)
    cfg.errors = copy_declared(_core.VehicleErrors(), s.vehicle, "VehicleErrors")
    cfg.mocap = copy_declared(_core.MotionCaptureParams(), s.sensors, "MotionCaptureParams")
    cfg.unmodelled = copy_declared(_core.UnmodelledDynamics(), s.unmodelled, "UnmodelledDynamics")
    cfg.reference = reference_filter_params(s)
    cfg.position = position_controller_params(s)
    for i, p in enumerate(axis_params(s, law)):
        cfg.set_axis(i, p)
    cfg.trajectory = trajectory_params(s)

    d = s.disturbances
    cfg.disturbances.drops = [_core.MassDrop(t, m) for t, m in zip(d.payload_drops.times,
                                                                   d.payload_drops.masses)]
    cfg.disturbances.ground_effect = copy_declared(_core.GroundEffectParams(), d.ground_effect,
                                                   "GroundEffectParams")
    cfg.disturbances.fans = [copy_declared(_core.FanParams(), f, "FanParams") for f in d.wind.fans]
    cfg.disturbances.turbulence = copy_declared(_core.TurbulenceParams(), d.wind, "TurbulenceParams")
    return cfg


def check_law(scenario: Scenario, law: str, sampled_check: bool = True,
              config: _core.FlightConfig | None = None) -> str | None:
    """None if the core accepts ``scenario`` flown by ``law`` (and, for SL-FLC with
    ``sampled_check``, its sampled loop is stable), else the one-line reason naming the key.
    ``config``: the scenario's FlightConfig for ``law`` when the caller has built it already."""
    reason = _controller_refusal(scenario, law, sampled_check)
    if reason is not None:
        return reason
    reason = _core.check_flight_config(config if config is not None else flight_config(scenario, law))
    if reason is not None:
        return reason
    try:
        _configured(scenario, law)
    except InputError as exc:
        return str(exc)
    return None


def check_scenario(scenario: Scenario, sampled_check: bool = True) -> str | None:
    """None if the core accepts ``scenario`` for each of its controllers, else the one-line reason
    (naming the scenario's key) of the first refusal."""
    for law in scenario.controllers:
        reason = check_law(scenario, law, sampled_check)
        if reason is not None:
            return reason
    return None


REFERENCE_NAMES = ("x_ref", "y_ref", "z_ref")
#: each recorded signal's unit, from the core's flight record
UNITS = {f["name"]: f["unit"] for f in _core.flight_record()}


def response_from_columns(label: str, columns: dict, exit_status: str, status: str | None = None,
                          **info) -> Response:
    """A Response from flight-record columns (simulation and real flights alike).

    ``status`` is the core's ExitStatus name; by default it is read from ``exit_status``'s first
    word (for logs of real flights, which end in words)."""
    grouped = set(STATE_NAMES) | set(INPUT_NAMES) | set(GAIN_NAMES) | set(DISTURBANCE_NAMES)
    grouped |= set(REFERENCE_NAMES) | {"time"}
    if status is None:
        status = "completed" if exit_status.startswith("completed") else "failed"
    return Response(
        label=label,
        time=columns["time"],
        states=np.vstack([columns[n] for n in STATE_NAMES]),
        state_names=STATE_NAMES,
        inputs=np.vstack([columns[n] for n in INPUT_NAMES]),
        input_names=INPUT_NAMES,
        gains=np.vstack([columns[n] for n in GAIN_NAMES]),
        gain_names=GAIN_NAMES,
        disturbance_estimate=np.vstack([columns[n] for n in DISTURBANCE_NAMES]),
        disturbance_names=DISTURBANCE_NAMES,
        reference=np.vstack([columns[n] for n in REFERENCE_NAMES]),
        reference_names=REFERENCE_NAMES,
        signals={k: np.asarray(v) for k, v in columns.items() if k not in grouped},
        status=status,
        exit_status=exit_status,
        info=info,
        units=UNITS,
    )


def simulate(scenario: Scenario, law: str, seed: int | None = None) -> Response:
    """Fly ``law`` through ``scenario`` in the C++ simulation.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario (see :func:`slflc.scenario.schema.load_scenario`).
    law : str
        One of :data:`slflc.scenario.schema.LAWS`.
    seed : int, optional
        Overrides the scenario's seed (noise, turbulence).

    Returns
    -------
    Response
        The whole record at the position controller's rate; ``info`` holds the run's counters.
    """
    if seed is not None and not (isinstance(seed, int) and 0 <= seed < 2**63):
        raise InputError(f"seed: must be an integer in [0, 2^63) (got {seed!r})")
    config = flight_config(scenario, law, seed)  # an unknown law is an InputError here
    reason = check_law(scenario, law, config=config)
    if reason is not None:
        raise InputError(f"{scenario.name}: {reason}")
    run = _core.simulate_flight(config)
    return response_from_columns(
        law, run["columns"], run["exit_status"], status=run["exit"].name,
        rejected_estimates=run["rejected_estimates"], sensor_faults=run["sensor_faults"],
        mixer_saturations=run["mixer_saturations"],
    )


def simulate_all(scenario: Scenario, laws=None, seed: int | None = None) -> ResponseSet:
    """Fly each of ``laws`` (None: the scenario's controllers) with the same seed."""
    laws = scenario.controllers if laws is None else list(laws)
    if not laws:
        raise InputError("controllers: name at least one law to fly")
    return ResponseSet({law: simulate(scenario, law, seed) for law in laws})


# ---- metrics (the paper's measures) ---------------------------------------------------------

def euclidean_error(r: Response) -> np.ndarray:
    e = np.vstack([r.signal(f"{a}_ref") - r.state(a) for a in POSITION])
    return np.sqrt((e**2).sum(axis=0))


def abs_z_error(r: Response) -> np.ndarray:
    return np.abs(r.signal("z_ref") - r.state("z"))


def metrics(r: Response, start: float = 0.0) -> dict:
    """Mean Euclidean and mean |z| error (m) from time ``start`` on."""
    keep = r.time >= start
    euclidean = euclidean_error(r)[keep]
    return {
        "mean_euclidean_error_m": float(euclidean.mean()),
        "mean_abs_z_error_m": float(abs_z_error(r)[keep].mean()),
        "max_euclidean_error_m": float(euclidean.max()),
        "exit_status": r.exit_status,
    }
