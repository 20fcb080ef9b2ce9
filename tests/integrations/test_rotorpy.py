"""SL-FLC and the other laws flying inside RotorPy (a simulator nobody here wrote), beside
RotorPy's own SE3Control, around a circle in RotorPy's constant wind."""

import math

import numpy as np
import pytest
from rotorpy.controllers.quadrotor_control import SE3Control
from rotorpy.vehicles.hummingbird_params import quad_params

from slflc import _core
from slflc.core.errors import InputError
from slflc.integrations.rotorpy import SlflcControl, euler_from_rotorpy_quaternion, fly_circle

DURATION = 15.0
LAWS = list(_core.laws)


@pytest.fixture(scope="module")
def flights():
    out = {"se3": fly_circle(SE3Control(quad_params), duration=DURATION)}
    for law in LAWS:
        out[law] = fly_circle(SlflcControl(quad_params, law), duration=DURATION)
    return out


@pytest.mark.slow
def test_every_law_flies_the_circle(flights):
    for name, f in flights.items():
        assert f["finite"], name
        # a lap of 1.26 m/s in 2.2 m/s of wind: every controller stays near the circle (INDI,
        # which RotorPy gives no measured acceleration, falls back to the velocity difference
        # and swings out furthest)
        assert f["mean_euclidean_error"] < 0.25, (name, f)
        assert f["max_euclidean_error"] < 1.0, (name, f)


@pytest.mark.slow
def test_learning_and_integral_laws_remove_the_winds_offset(flights):
    # constant wind is a nearly constant drag force: FLC (PD) keeps a steady offset d / k1,
    # while d_hat (SL-FLC), the integral (FLC-I) and the observer (DOB-FLC) cancel it
    flc = flights["flc"]["mean_euclidean_error"]
    for law in ("flc_i", "sl_flc", "dob_flc"):
        assert flights[law]["mean_euclidean_error"] < 0.6 * flc, (law, flights[law], flc)


def test_the_commands_rotorpy_reads_are_the_cores():
    c = SlflcControl(quad_params, "flc")
    state = {"x": np.array([0.0, 0.0, 1.0]), "v": np.zeros(3), "q": np.array([0, 0, 0, 1.0]),
             "w": np.zeros(3)}
    flat = {"x": np.array([0.5, 0.0, 1.0]), "x_dot": np.zeros(3), "x_ddot": np.zeros(3),
            "yaw": 0.0}
    out = c.update(0.0, state, flat)
    cmd = c.position_controller.update(state["x"], state["v"], np.zeros(3), flat["x"])
    # the same law from the same state: RotorPy gets the core's thrust and its attitude,
    # scalar-last; +x error pitches the nose down in FLU, i.e. a positive pitch (eq. 39)
    assert out["cmd_thrust"] == pytest.approx(cmd.thrust, rel=1e-12)
    w, x, y, z = cmd.quaternion
    assert np.allclose(out["cmd_q"], [x, y, z, w])
    assert euler_from_rotorpy_quaternion(out["cmd_q"])[1] > 0


def test_euler_matches_scipy():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(3)
    for _ in range(20):
        q = Rotation.random(random_state=rng).as_quat()
        yaw, pitch, roll = Rotation.from_quat(q).as_euler("ZYX")
        assert np.allclose(euler_from_rotorpy_quaternion(q), [roll, pitch, yaw], atol=1e-12)


def test_bad_input_is_one_line():
    with pytest.raises(InputError, match="must be one of"):
        SlflcControl(quad_params, "pid")
    with pytest.raises(InputError, match="quad_params"):
        SlflcControl({"m": 1.0})
    c = SlflcControl(quad_params, "sl_flc")
    state = {"x": np.array([math.nan, 0, 1.0]), "v": np.zeros(3), "q": np.zeros(4),
             "w": np.zeros(3)}
    flat = {"x": np.zeros(3), "x_dot": np.zeros(3), "x_ddot": np.zeros(3)}
    out = c.update(0.0, state, flat)  # rejected by the core: the last (level, hover) command
    assert np.isfinite(out["cmd_thrust"]) and np.isfinite(out["cmd_q"]).all()
    assert c.position_controller.rejected == 1


def test_an_implausible_state_is_refused_and_learns_nothing():
    c = SlflcControl(quad_params, "sl_flc")
    flat = {"x": np.array([0.0, 0.0, 1.0]), "x_dot": np.zeros(3), "x_ddot": np.zeros(3), "yaw": 0.0}
    state = lambda x: {"x": np.array([x, 0.0, 1.0]), "v": np.zeros(3),  # noqa: E731
                       "q": np.array([0, 0, 0, 1.0]), "w": np.zeros(3)}
    for k in range(10):
        c.update(0.01 * k, state(0.0), flat)
    gains = c.gains.copy()
    held = c.update(0.10, state(100.0), flat)  # 100 m in 10 ms: the sample is refused
    assert c.rejected == 1
    assert np.array_equal(c.gains, gains)
    assert np.isfinite(held["cmd_thrust"])
    c.update(0.11, state(0.0), flat)  # the vehicle where it was: accepted again
    assert c.rejected == 1
