"""What the core would refuse to fly in a scenario, naming the key, and the position controller it
accepts: the core's own checks, and for SL-FLC the sampled loop's stability
(:func:`slflc.scenario.stability.sampled_refusal`)."""

from __future__ import annotations

from slflc import _core
from slflc.core.errors import InputError
from slflc.scenario.configuration import (axis_params, controller_settings, flight_config,
                                          position_controller_params)
from slflc.scenario.schema import LAW_LABELS, Scenario
from slflc.scenario.stability import sampled_refusal


def _controller_refusal(scenario: Scenario, law: str, sampled_check: bool) -> str | None:
    """Why the core would not fly [controller] with ``law`` (or, for SL-FLC with
    ``sampled_check``, why its sampled loop is unstable), naming the key; None if it would."""
    if law not in LAW_LABELS:
        return f"controller: must be one of {', '.join(LAW_LABELS)} (got {law!r})"
    reason = _core.check_controller(controller_settings(scenario), law)
    # pid_equivalent is SL-FLC with its gains frozen: the same sampled loop
    if reason is None and law in ("sl_flc", "pid_equivalent") and sampled_check:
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
