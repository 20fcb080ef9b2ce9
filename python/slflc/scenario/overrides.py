"""A scenario with the command line's overrides (trajectory, airframe, hover thrust, duration,
seed), and the one law ``slflc fly`` flies."""

from __future__ import annotations

from slflc.core.errors import InputError
from slflc.scenario.files import parse_scenario
from slflc.scenario.schema import vehicle_with_airframe


FLY_DEFAULT_LAW = "sl_flc"  # what `slflc fly` flies when neither --controller nor the scenario says


def with_overrides(scenario, source: str = "scenario", **overrides):
    """``scenario`` with the command-line options that override its values.

    Parameters
    ----------
    scenario : slflc.scenario.schema.Scenario
        The scenario to start from.
    source : str
        Its name in messages (the file's path).
    **overrides
        ``trajectory`` (the trajectory's kind), ``airframe`` (of ``[vehicle]``: the keys the
        scenario takes from its airframe's preset take the new one's), ``hover_thrust`` (of
        ``[flight]``) and top-level
        fields (``duration``, ``seed``); None leaves the scenario's value.

    Returns
    -------
    slflc.scenario.schema.Scenario
        The scenario validated again with the overrides (an InputError names a bad one), or
        ``scenario`` itself when nothing is overridden.
    """
    given = {k: v for k, v in overrides.items() if v is not None}
    if not given:
        return scenario
    data = scenario.model_dump()
    if "trajectory" in given:
        data["trajectory"]["kind"] = given.pop("trajectory")
    if "airframe" in given:
        data["vehicle"] = vehicle_with_airframe(scenario.vehicle, given.pop("airframe"))
    if "hover_thrust" in given:
        data["flight"]["hover_thrust"] = given.pop("hover_thrust")
    data.update(given)
    return parse_scenario(data, source)


def fly_law(scenario, controller: str | None, source: str = "scenario") -> str:
    """The one law ``slflc fly`` flies.

    ``--controller`` wins; else the scenario's ``controllers`` if it names exactly one; else, when
    the scenario does not set ``controllers`` (or there is no scenario), SL-FLC. A scenario that
    names several laws is ambiguous for a flight of one: bad input.

    Parameters
    ----------
    scenario : slflc.scenario.schema.Scenario
        The scenario as loaded from its file (before any override).
    controller : str or None
        The ``--controller`` option.
    source : str
        The scenario's name in messages (its path).

    Returns
    -------
    str
        One of :data:`slflc.scenario.schema.LAWS`.

    Raises
    ------
    slflc.core.errors.InputError
        When the scenario names several laws and ``--controller`` does not choose one.
    """
    if controller:
        return controller
    if "controllers" not in scenario.model_fields_set:
        return FLY_DEFAULT_LAW
    if len(scenario.controllers) == 1:
        return scenario.controllers[0]
    raise InputError(f"{source}: controllers: names {len(scenario.controllers)} laws "
                     f"({', '.join(scenario.controllers)}) and fly flies one; choose it with "
                     "--controller")
