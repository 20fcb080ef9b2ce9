"""A law that can no longer fly ends the flight as failed, with its reason: a learnt gain that
leaves (0, inf) (eq. 10's feedback stabilises only with k1, k2 > 0, eq. 28) in the simulated
closed loop, and in the core's position controller that the runtime flies."""

from importlib.resources import files

import numpy as np
import pytest

from slflc import _core
from slflc.scenario.files import load_scenario
from slflc.scenario.schema import Scenario
from slflc.sim import flight
from slflc.sim.status import FAILED, flight_exit_code


def fast_learning_without_dead_zone(scenario, duration):
    """The scenario with SL-FLC's gain learning rates (eqs. 49-50) ten times the paper's and no
    dead zone (Remark 6): on Case III the wind's error drives k_x through zero."""
    c = scenario.controller
    controller = c.model_copy(update={
        "position_learning_rates": tuple(10 * a for a in c.position_learning_rates),
        "velocity_learning_rates": tuple(10 * a for a in c.velocity_learning_rates),
        "dead_zone_position": (0.0, 0.0, 0.0), "dead_zone_velocity": (0.0, 0.0, 0.0)})
    return scenario.model_copy(update={"controller": controller, "duration": duration})


def test_a_sign_flipped_gain_ends_the_simulated_flight_as_failed():
    case_III = load_scenario(files("slflc") / "scenarios" / "case_III_wind.toml")
    r = flight.simulate(fast_learning_without_dead_zone(case_III, 1400.0), "sl_flc")
    k_x = r.gains[list(r.gain_names).index("k_x")]
    assert r.status == "diverged" and flight_exit_code(r.exit_status) == FAILED
    assert r.exit_status.startswith("diverged: gain k_x left (0, inf)"), r.exit_status
    # it ends on the first sample whose k_x is not positive, well before the planned end
    assert k_x[-1] <= 0 and np.all(k_x[:-1] > 0)
    assert 1000.0 < r.time[-1] < 1400.0
    assert f"at t = {r.time[-1]:.6f} s" in r.exit_status


def test_the_paper_learning_rates_keep_the_gains_positive_and_complete():
    """The control: the same flight with the paper's rates and dead zone completes."""
    r = flight.simulate(Scenario(duration=30.0), "sl_flc")
    assert r.completed and (r.gains > 0).all()


def sl_flc_controller(alpha1):
    params = _core.PositionControllerParams()
    axis = _core.SlflcParams()
    axis.k1_des, axis.k2_des, axis.k1_initial, axis.k2_initial = 4.5, 4.0, 4.3, 3.8
    axis.alpha1, axis.alpha2, axis.alpha_d = alpha1, 0.0, 0.0
    return _core.PositionController(params, axis, axis, axis)


def step(controller, x, vx):
    estimate, reference = _core.VehicleEstimate(), _core.PositionReference()
    estimate.position, estimate.velocity = (x, 0.0, 0.0), (vx, 0.0, 0.0)
    return controller.update(estimate, reference, 0.01)


def test_the_core_reports_the_gain_that_left_its_domain_and_keeps_it():
    # e1 = 1 m, then a 10 m/s velocity jump: c of eq. 12 is about -1040 m/s^2, and eq. 17 moves
    # k1 by dt alpha1 c e1 = -10.4 alpha1, through zero for alpha1 = 1 but not for 0.1
    for alpha1, flips in ((0.1, False), (1.0, True)):
        c = sl_flc_controller(alpha1)
        step(c, -1.0, 0.0)
        assert c.fault is None  # the first step learns nothing (no x2' yet)
        step(c, -1.0, 10.0)
        assert (c.gains[0] <= 0) == flips
        assert (c.fault is not None) == flips
    assert c.fault.startswith("gain k_x left (0, inf): -"), c.fault
    step(c, 0.0, 0.0)  # the fault is kept until reset
    assert c.fault.startswith("gain k_x")
    c.reset()
    assert c.fault is None
