"""One declaration per parameter: the scenario schema and the core's check agree on every range.

The ranges live once, in the core's parameter lists (cpp/sim/include/slflc/sim/*.hpp); these tests
walk every declared parameter to its range's ends and just past them, and ask both the scenario
loader and the core whether the value is allowed: they must give the same answer, and a refusal
must name the scenario key.
"""

from __future__ import annotations

import math

import pytest

from slflc import _core
from slflc.sim import flight
from slflc.scenario import configuration
from slflc.core.parameters import TABLES, parameter_table_markdown
from slflc.scenario.schema import Scenario, ScenarioError
from slflc.scenario.files import parse_scenario

FAN = {"position": (2.2, 0.0, 0.9), "direction": (-1.0, 0.0, 0.0)}
BASE = {"duration": 0.5, "disturbances": {"wind": {"fans": [FAN]}}}

# where each declared struct sits in a FlightConfig
CORE_PATH = {
    "TricopterParams": lambda c: c.vehicle, "VehicleErrors": lambda c: c.errors,
    "MotionCaptureParams": lambda c: c.mocap, "ReferenceFilterParams": lambda c: c.reference,
    "TrajectoryParams": lambda c: c.trajectory,
    "GroundEffectParams": lambda c: c.disturbances.ground_effect,
    "FanParams": lambda c: c.disturbances.fans[0], "TurbulenceParams": lambda c: c.disturbances.turbulence,
    "FlightConfig": lambda c: c,
}


def scenario_with(section: str, name: str, value) -> dict:
    data = {"duration": 0.5, "disturbances": {"wind": {"fans": [dict(FAN)]}}}
    if section == "disturbances.wind.fans":
        data["disturbances"]["wind"]["fans"][0][name] = value
        return data
    target = data
    for part in [p for p in section.split(".") if p]:
        target = target.setdefault(part, {})
    target[name] = value
    return data


def probes(p: dict):
    """Values at and just past each end of the declared range, with whether each is inside."""
    lo, hi = p["lo"], p["hi"]
    yield lo, not p["lo_open"]
    yield math.nextafter(lo, -math.inf) if lo != 0 else -1e-12, False
    yield hi, not p["hi_open"]
    yield math.nextafter(hi, math.inf), False
    yield (lo + hi) / 2, True


SCENARIO_STRUCTS = set(CORE_PATH) | {"ControllerSettings"}
CASES = [(struct, p, value, inside) for struct, table in TABLES.items() if struct in SCENARIO_STRUCTS
         for p in table["parameters"] if p["kind"] not in ("flag", "integer")
         for value, inside in probes(p)]


def core_accepts(struct: str, name: str, value, kind: str) -> str | None:
    given = (value,) * 3 if kind == "vector" else value
    scenario = parse_scenario(BASE)
    if struct == "ControllerSettings":  # checked law by law, as each law configures it
        settings = configuration.controller_settings(scenario)
        setattr(settings, name, given)
        reasons = [_core.check_controller(settings, law) for law in scenario.controllers]
        return next((r for r in reasons if r is not None), None)
    config = configuration.flight_config(scenario, "flc")
    setattr(CORE_PATH[struct](config), name, given)
    return _core.check_flight_config(config)


@pytest.mark.parametrize("struct, p, value, inside", CASES,
                         ids=[f"{s}.{p['name']}={v!r}" for s, p, v, _ in CASES])
def test_schema_and_core_agree_at_the_ends_of_every_range(struct, p, value, inside):
    section, name = TABLES[struct]["section"], p["name"]
    given = (value,) * 3 if p["kind"] == "vector" else value
    core_reason = core_accepts(struct, name, value, p["kind"])
    try:
        parse_scenario(scenario_with(section, name, given), "x.toml", sampled_check=False)
        schema_reason = None
    except ScenarioError as exc:
        schema_reason = str(exc)
    assert (schema_reason is None) == (core_reason is None), (schema_reason, core_reason)
    if not inside:  # past the declared range: both refuse, naming the scenario key
        key = f"{section}.{name}" if section else name
        assert core_reason is not None and core_reason.startswith(key), core_reason
        assert schema_reason is not None and key.split(".")[-1] in schema_reason, schema_reason


def test_defaults_are_declared_once():
    """The scenario's defaults are the core's: a default scenario builds the default structs."""
    config = configuration.flight_config(Scenario(), "flc")
    for struct in ("TricopterParams", "MotionCaptureParams", "ReferenceFilterParams"):
        core_default = getattr(_core, struct)()
        for p in TABLES[struct]["parameters"]:
            ours, core = getattr(CORE_PATH[struct](config), p["name"]), getattr(core_default, p["name"])
            assert ours == core or (ours != ours and core != core)  # NaN: unset in both
    assert _core.TricopterParams().linear_drag == Scenario().vehicle.linear_drag


def test_cross_field_refusals_name_the_scenario_key():
    with pytest.raises(ScenarioError, match=r"sensors\.mocap_rate_hz: must not exceed physics_hz"):
        parse_scenario({"physics_hz": 500, "sensors": {"mocap_rate_hz": 800}})
    with pytest.raises(ScenarioError, match=r"disturbances\.payload_drops\.masses: must keep the vehicle"):
        parse_scenario({"disturbances": {"payload_drops": {"times": [1.0], "masses": [1.7]}}})
    with pytest.raises(ScenarioError, match=r"fans\.direction: must not be the zero vector"):
        parse_scenario({"disturbances": {"wind": {"fans": [{"position": (1, 0, 1),
                                                            "direction": (0, 0, 0)}]}}})


def test_the_parameter_tables_render_every_key():
    text = parameter_table_markdown()
    for table in TABLES.values():
        for p in table["parameters"]:
            assert f"| `{p['name']}` |" in text


def test_docs_parameter_tables_are_current():
    """docs/parameters.md is generated from the declarations (python -m slflc.core.parameters)."""
    import subprocess
    import sys
    from pathlib import Path

    docs = Path(__file__).resolve().parents[2] / "docs" / "parameters.md"
    if not docs.exists():
        pytest.skip("not run from a source tree")
    generated = subprocess.run([sys.executable, "-m", "slflc.core.parameters"], capture_output=True,
                               text=True, check=True).stdout
    assert docs.read_text(encoding="utf-8") == generated, "run: python -m slflc.core.parameters > docs/parameters.md"


@pytest.mark.parametrize("data, key", [
    ({"disturbances": {"wind": {"fans": [{"position": (80.0, 0.0, 1.5), "direction": (-1.0, 0.0, 0.0),
                                         "k_long": 10.0}]}}}, "disturbances.wind.fans.k_long"),
    ({"disturbances": {"ground_effect": {"enabled": True, "min_height_ratio": 0.1}}},
     "disturbances.ground_effect.min_height_ratio"),
    ({"vehicle": {"mass": "2.0"}}, "vehicle.mass"),
    ({"vehicle": {"inertia": ["0.03", "0.03", "0.03"]}}, "vehicle.inertia"),
    ({"controller": {"body_rate_terms": "off"}}, "controller.body_rate_terms"),
    ({"seed": True}, "seed"),
    ({"controller": {"position_gain_max": (-1.0, -1.0, -1.0)}}, "controller.position_gain_max"),
    ({"controller": {"position_gain_max": (1.0, 1.0, 1.0)}}, "controller.position_gain_max"),
    ({"duration": 36000, "physics_hz": 1000, "position_hz": 1000}, "duration"),
])
def test_what_would_not_fly_or_not_fit_is_refused_naming_its_key(data, key):
    """From an outside review: a far fan whose outlet speed overflows, ground effect below its
    singularity, strings and integers where numbers and booleans belong, gain bounds that exclude
    the initial gains, a record too large for memory."""
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        parse_scenario(data, "x.toml")


def test_a_law_chosen_after_loading_is_checked_as_if_the_scenario_named_it():
    s = parse_scenario({"controllers": ["flc"], "controller": {"integral_gains": (100.0, 100.0, 100.0)}})
    from slflc.core.errors import InputError
    with pytest.raises(InputError, match=r"controller\.integral_gains \(x, flc_i\)"):
        flight.simulate(s, "flc_i")


def test_a_payload_pick_up_is_a_negative_drop_bounded_by_the_empty_mass():
    picked = parse_scenario({"duration": 4.0, "trajectory": {"kind": "hover"},
                             "disturbances": {"payload_drops": {"times": [1.0, 2.0], "masses": [-0.3, 0.5]}}})
    r = flight.simulate(picked, "sl_flc")
    assert r.completed
    mass = r.signal("mass")
    assert mass.max() == pytest.approx(1.875 + 0.3) and mass[-1] == pytest.approx(1.875 - 0.2)
    with pytest.raises(ScenarioError, match=r"payload_drops\.masses: must keep the vehicle's mass"):
        parse_scenario({"disturbances": {"payload_drops": {"times": [1.0, 2.0], "masses": [-0.5, 2.1]}}})
    with pytest.raises(ScenarioError, match=r"payload_drops\.masses: must be finite, non-zero"):
        parse_scenario({"disturbances": {"payload_drops": {"times": [1.0], "masses": [0.0]}}})


def test_payload_steps_are_held_to_the_vehicle_s_empty_mass_when_it_is_given():
    case_i = load_case_data("case_I_mass.toml")
    parse_scenario(case_i)  # the four drops release the whole 0.457 kg: down to 1.418 exactly
    case_i["disturbances"]["payload_drops"]["masses"][-1] += 0.01
    with pytest.raises(ScenarioError, match=r"payload_drops\.masses: must keep the vehicle's mass in \[1\.418"):
        parse_scenario(case_i)
    with pytest.raises(ScenarioError, match=r"vehicle\.empty_mass: must not exceed the take-off mass"):
        parse_scenario({"vehicle": {"mass": 1.5, "empty_mass": 1.6}})


def load_case_data(name: str) -> dict:
    import tomllib
    from pathlib import Path

    return tomllib.loads((Path(__file__).resolve().parents[2] / "python/slflc/scenarios" / name).read_text())
