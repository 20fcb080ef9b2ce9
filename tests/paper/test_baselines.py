"""The baselines (not in the paper) in flight: SL-FLC's equivalent PID, L1 and INDI (cpp/tests/
baselines_test.cpp tests their equations and bounds on one axis)."""

import numpy as np
import pytest

from slflc import _core
from slflc.sim import flight
from slflc.scenario import configuration
from slflc.core.errors import InputError
from slflc.scenario.files import parse_scenario
from slflc.paper import case_studies


def _with_controller(scenario, **settings):
    return scenario.model_copy(update={"controller": scenario.controller.model_copy(update=settings)})


def test_pid_equivalent_flies_as_slflc_with_its_gains_frozen():
    # Case I (noise, mass drops, saturation limits): SL-FLC with alpha1 = alpha2 = 0 and the PID
    # derived from the same parameters give the same commands to rounding over the whole flight
    scenario = _with_controller(case_studies.load_case("case_I"),
                                position_learning_rates=(0.0, 0.0, 0.0),
                                velocity_learning_rates=(0.0, 0.0, 0.0))
    sl, pid = flight.simulate(scenario, "sl_flc"), flight.simulate(scenario, "pid_equivalent")
    assert sl.completed and pid.completed
    for axis, body in zip("xyz", "uvw"):
        a, b = sl.signal(f"a_cmd_{axis}"), pid.signal(f"a_cmd_{axis}")
        assert len(a) == len(b) > 1000
        assert np.max(np.abs(a - b)) < 1e-12
        # the PID's -q is SL-FLC's d_hat
        assert np.max(np.abs(sl.signal(f"d_hat_{body}") - pid.signal(f"d_hat_{body}"))) < 1e-12


def test_pid_equivalent_is_derived_from_slflcs_keys_only():
    scenario = case_studies.load_case("case_III")
    for sl, pid in zip(configuration.axis_params(scenario, "sl_flc"),
                       configuration.axis_params(scenario, "pid_equivalent")):
        kp, kd, ki = _core.pid_gains(pid)
        b1, b2, b3 = _core.stability_coefficients(sl.k1_initial, sl.k2_initial, sl.k1_des,
                                                  sl.k2_des, sl.alpha_d)
        assert (kp, kd, ki) == (b2, b1, b3)
        assert pid.disturbance_estimate_initial == sl.disturbance_estimate_initial
        assert pid.limits.acceleration_filter_tau == sl.limits.acceleration_filter_tau


def test_only_the_law_that_reads_the_accelerometer_sees_it():
    base = case_studies.load_case("case_III").model_copy(update={"duration": 20.0})
    noisy = base.model_copy(update={"sensors": base.sensors.model_copy(
        update={"accelerometer_noise": 1.0, "accelerometer_bias": (0.2, 0.0, 0.0)})})
    for law in ("flc", "sl_flc"):
        assert np.array_equal(flight.simulate(base, law).signal("a_cmd_x"),
                              flight.simulate(noisy, law).signal("a_cmd_x"))
    assert not np.array_equal(flight.simulate(base, "indi").signal("a_cmd_x"),
                              flight.simulate(noisy, "indi").signal("a_cmd_x"))


def test_l1s_filter_condition_refusal_names_the_scenario_key():
    scenario = _with_controller(parse_scenario({}), l1_lipschitz=(1e3, 1e3, 1e3))
    with pytest.raises(InputError, match=r"controller\.l1_filter_bandwidth \(x, l1\).*L1-norm"):
        flight.simulate(scenario, "l1")


def _slowest_decay(*coefficients) -> float:
    """The slowest decay rate (1/s) of the monic polynomial with these coefficients."""
    return float(-np.max(np.roots([1.0, *coefficients]).real))


@pytest.mark.parametrize("law", ["pid_equivalent", "l1", "indi"])
def test_each_baseline_rejects_the_payload_drops_of_case_i(law):
    # After each drop FLC settles at the offset d / k1, d = g (m0 / (m0 - released) - 1) the
    # excess of thrust over the lighter vehicle's weight. Over the last 5 s before the next drop
    # (9 s and more after it) each baseline's mean vertical error is at most its own error
    # without a drop (the mean |z| error of the first lap) plus what theory leaves of the offset:
    #   pid_equivalent: 2 e^{-sigma 9 s}, sigma the slowest decay of s^3 + b1 s^2 + b2 s + b3;
    #   l1: (1 - e^{-p Ts}) + 2 e^{-min(omega, sigma_bl) 9 s}, sigma_bl that of s^2 + k2 s + k1;
    #   indi: 2 e^{-sigma_bl 9 s} (no steady error).
    scenario = case_studies.load_case("case_I")
    c, z = scenario.controller, 2
    k1, k2 = c.position_gains_desired[z], c.velocity_gains_desired[z]
    sigma_bl = _slowest_decay(k2, k1)
    if law == "pid_equivalent":
        b1, b2, b3 = _core.stability_coefficients(
            c.position_gains_initial[z], c.velocity_gains_initial[z], k1, k2,
            c.disturbance_learning_rates[z])
        left = 2 * np.exp(-_slowest_decay(b1, b2, b3) * 9.0)
    elif law == "l1":
        ts = 1.0 / scenario.position_hz  # l1_adaptation_sample_time unset: every step
        left = (-np.expm1(-c.l1_predictor_pole[z] * ts)
                + 2 * np.exp(-min(c.l1_filter_bandwidth[z], sigma_bl) * 9.0))
    else:
        left = 2 * np.exp(-sigma_bl * 9.0)
    r = flight.simulate(scenario, law)
    assert r.completed, r.exit_status
    error = r.signal("z_ref") - r.signal("z")
    drops = scenario.disturbances.payload_drops
    floor = np.mean(np.abs(error[r.time < drops.times[0]]))
    m0, released = scenario.vehicle.mass, np.cumsum(drops.masses)
    for i in range(len(drops.times) - 1):
        d = 9.81 * (m0 / (m0 - released[i]) - 1.0)
        window = (r.time > drops.times[i + 1] - 5.0) & (r.time < drops.times[i + 1])
        assert abs(np.mean(error[window])) <= floor + left * d / k1, (i, left)


def test_the_python_outer_loop_passes_a_measured_acceleration_to_indi():
    # first step: with a measurement INDI starts its filters there (v = v_f + a_des - a_f with
    # v_f the held 0, a_f = 0.5); without one it has no acceleration yet and flies a_des
    import slflc

    def first_x_command(**kwargs):
        pc = slflc.PositionController("indi", {"k1": 2, "k2": 3}, None, None, mass=1.5)
        return pc.update((0.1, 0, 1), (0, 0, 0), (0, 0, 0), (0, 0, 1), **kwargs).acceleration_command[0]

    measured = first_x_command(acceleration=(0.5, 0.0, 0.0))
    assert first_x_command() == pytest.approx(-0.2)  # a_des = k1 e1 = 2 * -0.1
    assert measured == pytest.approx(-0.2 - 0.5)


def test_an_l1_sample_time_below_the_step_adapts_every_step():
    import slflc

    short = slflc.make_axis("l1", k1=4.5, k2=4.0, adaptation_sample_time=1e-9)
    every = slflc.make_axis("l1", k1=4.5, k2=4.0)
    for k in range(300):
        x, v = 1.0 - 0.003 * k, -0.3
        a, b = short.step(position=x, velocity=v, dt=0.01), every.step(position=x, velocity=v, dt=0.01)
        assert a.status == b.status
        assert a.command == b.command
