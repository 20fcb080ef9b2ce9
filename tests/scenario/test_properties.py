"""Property-based tests (hypothesis) of the bindings and of scenario loading.

Each test keeps a small budget (max_examples 100-200) so the file runs in seconds in CI.
"""

import math
import os
import tempfile

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import slflc
from slflc.scenario import schema as sc
from slflc.scenario import files

BUDGET = settings(max_examples=150, deadline=None,
                  suppress_health_check=[HealthCheck.too_slow])

# Any float: ordinary, huge, denormal, +-0, +-inf, NaN.
any_float = st.one_of(
    st.floats(-10, 10),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 5e-324, -5e-324, 1e-310, 1e154, -1e155, 1e307, -1e308,
                     math.inf, -math.inf, math.nan]),
)
dt_float = st.one_of(st.floats(1e-4, 0.1), any_float)

LAW_FIELDS = {
    "flc": dict(k1=st.floats(0.1, 100), k2=st.floats(0.1, 100),
                disturbance_offset=st.floats(-5, 5)),
    "flc_i": dict(k1=st.floats(1, 100), k2=st.floats(1, 100), k_int=st.floats(0.01, 0.9),
                  integral_limit=st.one_of(st.none(), st.floats(0.1, 100))),
    "sl_flc": dict(k1_des=st.floats(0.5, 50), k2_des=st.floats(0.5, 50),
                   k1_initial=st.floats(0.5, 50), k2_initial=st.floats(0.5, 50),
                   alpha1=st.floats(0, 2), alpha2=st.floats(0, 2), alpha_d=st.floats(0, 5),
                   dead_zone_e1=st.floats(0, 0.5), dead_zone_e2=st.floats(0, 0.5),
                   allow_unstable=st.booleans()),
    "dob_flc": dict(k1=st.floats(0.1, 100), k2=st.floats(0.1, 100),
                    observer_gain=st.floats(0.1, 50)),
}


GOOD = {"sl_flc": dict(k1_des=25, k2_des=10, k1_initial=9, k2_initial=3, alpha1=0.75,
                      alpha2=0.75, alpha_d=3)}


@st.composite
def axis_and_limits(draw, law):
    fields = {name: draw(strategy) for name, strategy in LAW_FIELDS[law].items()}
    # now and then one field (or a limit) from anywhere, which configure() must check
    if draw(st.booleans()):
        name = draw(st.sampled_from(sorted(fields)))
        fields[name] = draw(any_float)
    lo, hi = None, None
    if draw(st.booleans()):
        a, b = draw(st.floats(-50, 50)), draw(st.floats(-50, 50))
        lo, hi = min(a, b), max(a, b) + 1.0
        fields.update(command_min=lo, command_max=hi)
    if law == "flc_i" and "k_int" in fields and isinstance(fields["k_int"], float):
        fields["k_int"] = fields["k_int"] * abs(fields["k1"]) * abs(fields["k2"])
    try:
        axis = slflc.make_axis(law, fields)
    except ValueError as exc:
        assert "\n" not in str(exc)
        axis = slflc.make_axis(law, GOOD.get(law))
        lo, hi = None, None
    return axis, lo, hi


step_inputs = st.tuples(any_float, any_float, any_float, any_float, any_float, dt_float,
                        st.one_of(st.just(math.nan), any_float))


@pytest.mark.parametrize("law", sorted(LAW_FIELDS))
@BUDGET
@given(data=st.data())
def test_axis_command_always_finite_and_within_bounds(law, data):
    axis, lo, hi = data.draw(axis_and_limits(law))
    steps = data.draw(st.lists(step_inputs, min_size=1, max_size=40))
    rejected = 0
    for x1, x2, r1, r2, r2_dot, dt, acc in steps:
        out = axis.step(position=x1, velocity=x2, reference_position=r1,
                        reference_velocity=r2, reference_acceleration=r2_dot, dt=dt,
                        acceleration=acc)
        assert math.isfinite(out.command)
        if lo is not None:
            assert lo <= out.command <= hi
        rejected += out.rejected
        assert math.isfinite(axis.k1) and math.isfinite(axis.k2)
        assert math.isfinite(axis.disturbance_estimate)
    counters = axis.counters
    assert counters["steps"] == len(steps)
    assert counters["rejected"] == rejected
    assert counters["saturated"] <= len(steps) - rejected


# --- scenario loading ---------------------------------------------------------------------------

SECTION_KEYS = {
    "vehicle": ["mass", "inertia", "thrust_coefficient", "roll_bias", "quadratic_drag"],
    "controller": ["position_gains_desired", "integral_gains", "tilt_max_deg", "mass",
                   "thrust_max_ratio", "body_rate_terms"],
    "trajectory": ["kind", "center", "period", "radius"],
    "sensors": ["mocap_rate_hz", "latency", "analytic_reference"],
    "disturbances": ["payload_drops", "wind", "ground_effect"],
    "flight": ["rate_hz", "failsafe", "geofence_min", "geofence_max", "anchor"],
}
TOP_KEYS = ["name", "description", "duration", "seed", "controllers", "physics_hz",
            "position_hz", *SECTION_KEYS]
odd_text = st.text(max_size=12)
scalars = st.one_of(
    st.none(), st.booleans(), st.integers(), st.integers(-2**80, 2**80), any_float, odd_text,
    st.sampled_from(["flc", "sl_flc", "hover", "figure_eight", "hold", "current"]),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(st.one_of(odd_text, st.sampled_from(TOP_KEYS)),
                                            inner, max_size=4)),
    max_leaves=12,
)


@st.composite
def scenario_dicts(draw):
    data = {}
    for key in draw(st.lists(st.one_of(st.sampled_from(TOP_KEYS), odd_text), max_size=5)):
        if key in SECTION_KEYS and draw(st.booleans()):
            names = draw(st.lists(st.one_of(st.sampled_from(SECTION_KEYS[key]), odd_text),
                                  max_size=4))
            data[key] = {n: draw(values) for n in names}
        else:
            data[key] = draw(values)
    return data


def assert_one_line_or_scenario(call):
    try:
        result = call()
    except ValueError as exc:
        message = str(exc)
        assert message and "\n" not in message and "\r" not in message, repr(message)
        return
    assert isinstance(result, sc.Scenario)


@BUDGET
@given(scenario_dicts())
def test_parse_scenario_gives_a_scenario_or_a_one_line_value_error(data):
    assert_one_line_or_scenario(lambda: files.parse_scenario(data, "random.toml"))


def toml_value(draw):
    return draw(st.one_of(
        st.integers(-2**70, 2**70).map(str), st.floats(allow_nan=True).map(repr),
        st.sampled_from(["inf", "-inf", "nan", "true", "false", '"flc"', '"x"', "[]",
                         "[1.0, 2.0, 3.0]", "[1, 2]", '["sl_flc", "flc"]', "{}", "1979-05-27",
                         "0x1F", "1e400", "'''a\nb'''", '"\\u0000"', "[[1]]"]),
        odd_text.map(repr),
    ))


@st.composite
def toml_texts(draw):
    lines = []
    for _ in range(draw(st.integers(0, 8))):
        kind = draw(st.integers(0, 9))
        if kind == 0:
            lines.append(f"[{draw(st.sampled_from([*SECTION_KEYS, 'disturbances.wind', 'x']))}]")
        elif kind == 1:
            lines.append(draw(st.text(max_size=20)))  # anything at all
        elif kind == 2:
            lines.append("[[disturbances.wind.fans]]")
        else:
            keys = [k for ks in SECTION_KEYS.values() for k in ks] + TOP_KEYS
            lines.append(f"{draw(st.sampled_from(keys))} = {toml_value(draw)}")
    return "\n".join(lines)


@BUDGET
@given(st.one_of(toml_texts(), st.text(max_size=60), st.binary(max_size=40)))
def test_load_scenario_gives_a_scenario_or_a_one_line_value_error(text):
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "random.toml")
        with open(path, "wb") as f:
            f.write(text if isinstance(text, bytes) else text.encode("utf-8", "surrogatepass"))
        assert_one_line_or_scenario(lambda: files.load_scenario(path))


def test_load_scenario_names_the_file_for_bad_encoding_and_deep_nesting(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"name = \"\xff\xfe\"\n")
    with pytest.raises(ValueError, match=r"bad\.toml: not UTF-8") as exc:
        files.load_scenario(bad)
    assert "\n" not in str(exc.value)
    deep = tmp_path / "deep.toml"
    deep.write_text("duration = " + "[" * 100000 + "]" * 100000 + "\n")
    with pytest.raises(ValueError, match=r"deep\.toml: ") as exc:
        files.load_scenario(deep)
    assert "\n" not in str(exc.value)


def test_unknown_key_with_a_newline_stays_on_one_line():
    with pytest.raises(ValueError) as exc:
        files.parse_scenario({"vehicle": {"ma\nss": 1}}, "x.toml")
    assert "\n" not in str(exc.value) and "x.toml" in str(exc.value)


# --- read-only parameters -----------------------------------------------------------------------

@pytest.mark.parametrize("law, field", [("flc", "k1"), ("flc_i", "k1"), ("sl_flc", "alpha_d"),
                                        ("dob_flc", "observer_gain")])
def test_mutating_returned_params_does_not_affect_the_axis(law, field):
    axis = slflc.make_axis(law, GOOD.get(law))
    before = axis.step(position=1.0, velocity=0.5, dt=0.01).command
    params = axis.params
    setattr(params, field, math.nan)
    params.limits.command_max = -1e300
    assert not math.isnan(getattr(axis.params, field))
    assert math.isnan(axis.params.limits.command_max)
    axis.reset()
    after = axis.step(position=1.0, velocity=0.5, dt=0.01)
    assert after.command == before and not after.rejected
