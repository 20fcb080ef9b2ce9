"""The core's structs configured from a scenario: the controller's settings, each axis' parameters,
the trajectory, the set-point filter and the whole flight. Translation only: what the core would
refuse is :mod:`slflc.scenario.checks`'."""

from __future__ import annotations

from slflc import _core
from slflc.core.errors import InputError
from slflc.core.parameters import copy_declared
from slflc.scenario.schema import LAW_LABELS, Scenario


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
