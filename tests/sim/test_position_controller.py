"""slflc.PositionController, the public outer loop: built from plain values, numpy in, a
quaternion, Euler angles and the thrust out, every number from the core."""

import inspect
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import slflc
from slflc import _core
from slflc.scenario import checks
from slflc.scenario import configuration
from slflc.core.errors import InputError
from slflc.vehicle import frames
from slflc.scenario.schema import LAWS, Controller, Scenario, Vehicle

G = 9.81
M = 1.875
BUDGET = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
PAPER = dict(x={"k1": 4.5, "k2": 4.0}, y={"k1": 4.7, "k2": 4.1}, z={"k1": 8.0, "k2": 3.8})


def flc(**kw):
    return slflc.PositionController("flc", **PAPER, **{"mass": M, **kw})


def hover(pc, **kw):
    return pc.update(np.array([0.0, 0.0, 1.5]), np.zeros(3), np.zeros(3),
                     np.array([0.0, 0.0, 1.5]), **kw)


def rotation(roll, pitch, yaw):
    """R = Rz(yaw) Ry(pitch) Rx(roll), built from the elementary rotations."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def quaternion_matrix(q):
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def total_tilt(cmd):
    return math.acos(min(1.0, math.cos(cmd.roll) * math.cos(cmd.pitch)))


# ---- the result ------------------------------------------------------------------------------

def test_exported_from_the_package():
    assert slflc.PositionController is slflc.sim.position_controller.PositionController
    assert slflc.PositionCommand is slflc.sim.position_controller.PositionCommand


def test_result_shapes_types_and_immutability():
    cmd = flc().update([0.1, 0.2, 1.0], [0, 0, 0], [0, 0, 0.3], [0.5, -0.2, 1.5],
                       reference_yaw=0.3)
    assert cmd.quaternion.shape == (4,) and cmd.quaternion.dtype == float
    assert cmd.euler.shape == (3,) and cmd.acceleration_command.shape == (3,)
    assert all(isinstance(v, float) for v in (cmd.roll, cmd.pitch, cmd.yaw, cmd.thrust,
                                               cmd.thrust_ratio))
    assert isinstance(cmd.tilt_limited, bool) and isinstance(cmd.thrust_limited, bool)
    assert cmd.status == slflc.StepStatus.ok and not cmd.rejected
    np.testing.assert_array_equal(cmd.euler, [cmd.roll, cmd.pitch, cmd.yaw])
    assert cmd.thrust_ratio == pytest.approx(cmd.thrust / (M * G), rel=1e-15)
    with pytest.raises(AttributeError):
        cmd.thrust = 0.0
    with pytest.raises(ValueError):
        cmd.quaternion[0] = 2.0


def test_hover_gives_m_g_and_the_identity_yaw_quaternion():
    cmd = hover(flc())
    assert cmd.thrust == pytest.approx(M * G, rel=1e-15)
    assert cmd.thrust_ratio == pytest.approx(1.0, rel=1e-15)
    np.testing.assert_array_equal(cmd.quaternion, [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(cmd.euler, [0.0, 0.0, 0.0])
    assert not cmd.tilt_limited and not cmd.thrust_limited
    # a yawed hover: a rotation about z by the reference's yaw
    yaw = 1.1
    cmd = hover(flc(), reference_yaw=yaw)
    assert cmd.yaw == yaw
    np.testing.assert_allclose(cmd.quaternion, [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)],
                               atol=1e-16)
    assert cmd.thrust == pytest.approx(M * G, rel=1e-15)


def test_quaternion_is_the_rotation_of_the_euler_angles():
    rng = np.random.default_rng(3)
    pc = flc(tilt_max_deg=60)
    for _ in range(200):
        cmd = pc.update(rng.uniform(-2, 2, 3), rng.uniform(-1, 1, 3), rng.uniform(-0.3, 0.3, 3),
                        rng.uniform(-2, 2, 3), reference_yaw=rng.uniform(-math.pi, math.pi))
        q = cmd.quaternion
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
        np.testing.assert_allclose(quaternion_matrix(q), rotation(*cmd.euler), atol=1e-15)
        np.testing.assert_allclose(frames.euler_from_quaternion(q), cmd.euler, atol=1e-12)


def test_positive_pitch_moves_plus_x_and_positive_roll_minus_y():
    ahead = flc().update([0, 0, 1], [0, 0, 0], [0, 0, 0], [1, 0, 1])
    assert ahead.pitch > 0 and ahead.roll == 0 and ahead.acceleration_command[0] > 0
    left = flc().update([0, 0, 1], [0, 0, 0], [0, 0, 0], [0, 1, 1])
    assert left.roll < 0 and left.pitch == 0 and left.acceleration_command[1] > 0


# ---- it is the core ---------------------------------------------------------------------------

def raw_step(core, position, velocity, attitude, rates, ref_p, ref_v, ref_a, ref_yaw, dt):
    est = _core.VehicleEstimate()
    est.position, est.velocity, est.rates = tuple(position), tuple(velocity), tuple(rates)
    est.roll, est.pitch, est.yaw = attitude
    ref = _core.PositionReference()
    ref.position, ref.velocity, ref.acceleration = tuple(ref_p), tuple(ref_v), tuple(ref_a)
    ref.yaw = ref_yaw
    return core.update(est, ref, dt)


def random_inputs(rng, k):
    values = [rng.uniform(-2, 2, 3), rng.uniform(-1, 1, 3), rng.uniform(-0.3, 0.3, 3),
              rng.uniform(-0.5, 0.5, 3), rng.uniform(-3, 3, 3), rng.uniform(-1, 1, 3),
              rng.uniform(-1, 1, 3), float(rng.uniform(-3, 3)), 0.01]
    if k % 17 == 5:  # now and then a bad estimate, reference or dt
        values[k % 7 % 4][k % 3] = math.nan
    if k % 23 == 7:
        values[8] = -1.0
    return values


def assert_same(cmd, raw, mass):
    assert cmd.roll == raw.roll and cmd.pitch == raw.pitch and cmd.yaw == raw.yaw
    assert cmd.thrust == raw.thrust and cmd.thrust_ratio == raw.thrust / (mass * G)
    assert cmd.tilt_limited == raw.tilt_limited and cmd.thrust_limited == raw.thrust_limited
    assert cmd.status == raw.status
    assert tuple(cmd.acceleration_command) == raw.axis_commands
    assert tuple(cmd.quaternion) == _core.quaternion_from_euler(raw.roll, raw.pitch, raw.yaw)


@pytest.mark.parametrize("law", LAWS)
def test_from_scenario_steps_exactly_as_the_core_the_simulation_flies(law):
    scenario = Scenario()
    pc = slflc.PositionController.from_scenario(scenario, law)
    raw = checks.position_controller(scenario, law)
    rng = np.random.default_rng(11)
    for k in range(300):
        p, v, att, rates, rp, rv, ra, yaw, dt = random_inputs(rng, k)
        cmd = pc.update(p, v, att, rp, rv, ra, rates=rates, reference_yaw=yaw, dt=dt)
        assert_same(cmd, raw_step(raw, p, v, att, rates, rp, rv, ra, yaw, dt), pc.mass)
    np.testing.assert_array_equal(pc.gains.ravel(), raw.gains)
    np.testing.assert_array_equal(pc.disturbance_estimates, raw.disturbance_estimates)
    assert pc.rejected == raw.rejected > 0


def test_plain_values_configure_the_core_as_by_hand():
    pc = slflc.PositionController("dob_flc", {"k1": 2, "k2": 3, "observer_gain": 2},
                                  {"k1": 4, "k2": 5, "observer_gain": 1}, None, mass=2.5,
                                  tilt_max_deg=25, thrust_min_ratio=0.2, thrust_max_ratio=1.5,
                                  body_rate_terms=False)
    params = _core.PositionControllerParams()
    params.mass, params.gravity, params.tilt_max = 2.5, G, math.radians(25)
    params.thrust_min, params.thrust_max = 0.2 * 2.5 * G, 1.5 * 2.5 * G
    params.body_rate_terms = False
    raw = _core.PositionController(
        params, slflc.make_params("dob_flc", k1=2, k2=3, observer_gain=2),
        slflc.make_params("dob_flc", k1=4, k2=5, observer_gain=1), slflc.make_params("dob_flc"))
    assert pc.thrust_limits == (params.thrust_min, params.thrust_max)
    rng = np.random.default_rng(5)
    for k in range(200):
        p, v, att, rates, rp, rv, ra, yaw, dt = random_inputs(rng, k)
        cmd = pc.update(p, v, att, rp, rv, ra, rates=rates, reference_yaw=yaw, dt=dt)
        assert_same(cmd, raw_step(raw, p, v, att, rates, rp, rv, ra, yaw, dt), 2.5)


def test_a_scenarios_axis_parameters_give_the_same_controller():
    scenario = Scenario()
    c = scenario.controller
    for law in LAWS:
        plain = slflc.PositionController(law, *configuration.axis_params(scenario, law),
                                         mass=configuration.model_mass(scenario),
                                         tilt_max_deg=c.tilt_max_deg,
                                         thrust_min_ratio=c.thrust_min_ratio,
                                         thrust_max_ratio=c.thrust_max_ratio)
        other = slflc.PositionController.from_scenario(scenario, law)
        for k in range(50):
            args = ([0.01 * k, 0, 1.4], [0.1, 0, 0], [0, 0.01, 0], [0.5, 0.2, 1.5])
            a, b = plain.update(*args), other.update(*args)
            assert (a.roll, a.pitch, a.thrust) == (b.roll, b.pitch, b.thrust)


def test_defaults_are_the_scenarios():
    parameters = inspect.signature(slflc.PositionController).parameters
    defaults = {name: p.default for name, p in parameters.items()}
    paper = Controller()
    for name in ("tilt_max_deg", "thrust_min_ratio", "thrust_max_ratio", "body_rate_terms"):
        assert defaults[name] == getattr(paper, name)
    pc = slflc.PositionController.from_scenario(Scenario(), "flc")
    assert pc.mass == Vehicle().mass and pc.tilt_max_deg == paper.tilt_max_deg


# ---- limits and bad input ---------------------------------------------------------------------

finite_or_huge = st.one_of(st.floats(-5, 5), st.floats(-1e6, 1e6))
any_float = st.one_of(finite_or_huge, st.floats(allow_nan=True, allow_infinity=True),
                      st.sampled_from([math.nan, math.inf, -math.inf, 1e300, 5e-324]))
triple = st.lists(finite_or_huge, min_size=3, max_size=3)
any_triple = st.lists(any_float, min_size=3, max_size=3)


@BUDGET
@given(law=st.sampled_from(LAWS), inputs=st.lists(triple, min_size=7, max_size=7),
       yaw=finite_or_huge, tilt=st.floats(5, 79), low=st.floats(0, 0.99),
       high=st.one_of(st.none(), st.floats(1.01, 5)))
def test_limits_hold_for_any_inputs(law, inputs, yaw, tilt, low, high):
    pc = slflc.PositionController(
        law, *configuration.axis_params(Scenario(), law), mass=M, tilt_max_deg=tilt,
        thrust_min_ratio=low, thrust_max_ratio=high)
    p, v, att, rates, rp, rv, ra = inputs
    for _ in range(3):
        cmd = pc.update(p, v, att, rp, rv, ra, rates=rates, reference_yaw=yaw)
        assert all(math.isfinite(x) for x in (*cmd.quaternion, *cmd.euler, cmd.thrust))
        assert total_tilt(cmd) <= math.radians(tilt) + 1e-12
        assert low - 1e-15 <= cmd.thrust_ratio <= (math.inf if high is None else high + 1e-15)
        if cmd.tilt_limited:
            assert total_tilt(cmd) == pytest.approx(math.radians(tilt), abs=1e-9)
        if cmd.thrust_limited:
            assert cmd.thrust in pc.thrust_limits


def test_each_limit_and_its_flag():
    far_horizontal = ([0, 0, 1], [0, 0, 0], [0, 0, 0], [30, -30, 1])
    cmd = flc().update(*far_horizontal)
    assert cmd.tilt_limited and not cmd.thrust_limited
    assert total_tilt(cmd) == pytest.approx(math.radians(35), abs=1e-12)
    up = flc().update([0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 50])
    assert up.thrust_limited and up.thrust_ratio == pytest.approx(1.95) and not up.tilt_limited
    down = flc().update([0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, -50])
    assert down.thrust_limited and down.thrust_ratio == pytest.approx(0.1)
    both = flc(tilt_max_deg=20).update([0, 0, 0], [0, 0, 0], [0, 0, 0], [30, 30, 50])
    assert both.tilt_limited and both.thrust_limited
    assert total_tilt(both) == pytest.approx(math.radians(20), abs=1e-12)
    unbounded = flc(thrust_max_ratio=None).update([0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 50])
    assert not unbounded.thrust_limited and unbounded.thrust_ratio > 5
    assert flc(thrust_max_ratio=None).thrust_limits[1] == math.inf


@BUDGET
@given(law=st.sampled_from(LAWS), inputs=st.lists(any_triple, min_size=7, max_size=7),
       yaw=any_float, dt=st.one_of(st.just(0.01), any_float))
def test_nan_or_inf_input_never_gives_a_nan_command(law, inputs, yaw, dt):
    pc = slflc.PositionController.from_scenario(Scenario(), law)
    hover(pc)
    p, v, att, rates, rp, rv, ra = inputs
    cmd = pc.update(p, v, att, rp, rv, ra, rates=rates, reference_yaw=yaw, dt=dt)
    assert all(math.isfinite(x) for x in (*cmd.quaternion, *cmd.euler, cmd.thrust,
                                           cmd.thrust_ratio, *cmd.acceleration_command))
    values = [x for t in inputs for x in t] + [yaw, dt]
    if not all(math.isfinite(x) for x in values):
        assert cmd.rejected and pc.rejected == 1
    lo, hi = pc.thrust_limits
    assert lo <= cmd.thrust <= hi


def test_a_rejected_step_holds_the_last_command():
    pc = flc()
    first = pc.update([0, 0, 1], [0, 0, 0], [0, 0, 0], [0.4, 0.1, 1.2])
    for bad in (dict(position=[math.nan, 0, 1]), dict(velocity=[0, math.inf, 0]),
                dict(attitude=[0, 0, 1e7]), dict(reference_position=[0, math.nan, 1])):
        args = dict(position=[0, 0, 1], velocity=[0, 0, 0], attitude=[0, 0, 0],
                    reference_position=[0.4, 0.1, 1.2])
        args.update(bad)
        held = pc.update(**args)
        assert held.rejected
        assert (held.roll, held.pitch, held.thrust) == (first.roll, first.pitch, first.thrust)
    assert pc.update([0, 0, 1], [0, 0, 0], [0, 0, 0], [0, 0, 1], dt=0.0).status == \
        slflc.StepStatus.rejected_dt
    assert pc.rejected == 5
    pc.reset()
    assert pc.rejected == 0
    held = pc.update([math.nan] * 3, [0, 0, 0], [0, 0, 0], [0, 0, 0])
    assert (held.roll, held.pitch, held.thrust_ratio) == (0.0, 0.0, 1.0)  # level at m g


def test_gains_and_disturbance_estimates_follow_the_core():
    pc = slflc.PositionController.from_scenario(Scenario(), "sl_flc")
    assert pc.gains.shape == (2, 3) and pc.disturbance_estimates.shape == (3,)
    np.testing.assert_array_equal(pc.gains, [Controller().position_gains_initial,
                                             Controller().velocity_gains_initial])
    for _ in range(100):  # hold 0.5 m below the set-point: d_hat learns
        pc.update([0, 0, 1.0], [0, 0, 0], [0, 0, 0], [0, 0, 1.5])
    assert pc.disturbance_estimates[2] != 0.0
    pc.reset()
    np.testing.assert_array_equal(pc.disturbance_estimates, [0, 0, 0])


# ---- errors -----------------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, names", [
    (dict(law="pid"), "law"),
    (dict(mass=0.0), "mass: must be in (0, 10000] kg"),
    (dict(mass=-1.0), "mass"), (dict(mass=math.nan), "mass"), (dict(mass=1e5), "mass"),
    (dict(mass="1.8"), "mass: must be a number"), (dict(mass=True), "mass"),
    (dict(tilt_max_deg=0.0), "tilt_max_deg: must be in (0, 80) deg"),
    (dict(tilt_max_deg=80.0), "tilt_max_deg"), (dict(tilt_max_deg=math.inf), "tilt_max_deg"),
    (dict(thrust_min_ratio=-0.1), "thrust_min_ratio: must be in [0, 1)"),
    (dict(thrust_min_ratio=1.0), "thrust_min_ratio"),
    (dict(thrust_max_ratio=1.0), "thrust_max_ratio: must be in (1, 5]"),
    (dict(thrust_max_ratio=6.0), "thrust_max_ratio"),
    (dict(thrust_max_ratio=math.nan), "thrust_max_ratio"),
    (dict(body_rate_terms="yes"), "body_rate_terms"),
    (dict(x={"k1": -1.0}), "x.k1: must be in (0, 10000]"),
    (dict(y={"gain": 1.0}), "y.gain: unknown field for flc"),
    (dict(z="an sl_flc parameter set"), "z: must be a mapping of flc fields"),
    (dict(z=3.0), "z: must be a mapping"),
])
def test_bad_values_are_one_line_errors_naming_the_argument(kwargs, names):
    args = {"law": "flc", "mass": M, **kwargs}
    if args.get("z") == "an sl_flc parameter set":  # made here: one made at import would leak
        args["z"] = slflc.make_params("sl_flc", alpha_d=1.0)
    with pytest.raises(InputError) as info:
        slflc.PositionController(args.pop("law"), **args)
    message = str(info.value)
    assert message.startswith(names) and "\n" not in message


def test_an_unknown_law_in_a_scenario_is_an_input_error():
    with pytest.raises(InputError, match="(controller|law): must be one of"):
        slflc.PositionController.from_scenario(Scenario(), "pid")


@pytest.mark.parametrize("name, value, message", [
    ("position", [0.0, 0.0], "position: must be an array of shape (3,) (got shape (2,))"),
    ("velocity", np.zeros((3, 1)), "velocity: must be an array of shape (3,) (got shape (3, 1))"),
    ("attitude", 0.0, "attitude: must be an array of shape (3,) (got shape ())"),
    ("reference_position", "abc", "reference_position: must be an array of 3 real numbers"),
    ("reference_velocity", [1, 2, 3, 4], "reference_velocity: must be an array of shape (3,)"),
    ("reference_acceleration", [[0, 1], [2]], "reference_acceleration: must be an array"),
    ("rates", [1j, 0, 0], "rates: must be an array of 3 real numbers"),
    ("attitude", None, "attitude: must be an array of 3 real numbers"),
    ("reference_yaw", "north", "reference_yaw: must be a number"),
    ("dt", None, "dt: must be a number"),
])
def test_wrong_shapes_and_types_are_named(name, value, message):
    args = dict(position=np.zeros(3), velocity=np.zeros(3), attitude=np.zeros(3),
                reference_position=np.zeros(3))
    args[name] = value
    pc = flc()
    with pytest.raises(InputError) as info:
        pc.update(**args)
    assert str(info.value).startswith(message)
    assert pc.rejected == 0  # nothing reached the core


def test_lists_tuples_and_integer_arrays_are_arrays_too():
    a = flc().update([0, 0, 1], (0, 0, 0), np.zeros(3, dtype=np.float32),
                     np.array([1, 0, 2]))
    b = flc().update(np.array([0.0, 0, 1]), np.zeros(3), np.zeros(3), np.array([1.0, 0, 2]))
    assert (a.roll, a.pitch, a.thrust) == (b.roll, b.pitch, b.thrust)
