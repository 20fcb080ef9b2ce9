"""The vehicle's acceleration response identified on the simulated vehicle, and the pre-flight
refusal built on it, against flights: the refusal must not accept what then loses the
trajectory, and its predicted boundary must lie near where the flights lose it (issue 22)."""

from __future__ import annotations

import time
import warnings

import numpy as np
import pytest

from slflc.experiments import onset
from slflc.scenario import stability, vehicle_response
from slflc.scenario.files import load_scenario
from slflc.sim import flight

SCENARIOS = "python/slflc/scenarios/"
CASE_III = SCENARIOS + "case_III_wind.toml"


@pytest.fixture(autouse=True)
def quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield


def test_the_identified_response_reproduces_the_simulated_step():
    s = load_scenario(CASE_III)
    x, y, z = vehicle_response.acceleration_response(s)
    # fitted to the measured velocity within 2 mm/s per m/s^2 of step (its peak: about 1.8 m/s)
    assert max(r.fit_rms for r in (x, y, z)) < 3e-3
    # horizontally the attitude loop, rotors, set-point path and motion capture: a delay of tens of
    # ms and a lag; vertically the rotors alone; drag ~ linear_drag / mass on every axis
    assert 0.02 < x.delay_s < 0.15 and 0.02 < y.delay_s < 0.15 and z.delay_s < 0.03
    assert z.equivalent_lag_s < 0.5 * x.equivalent_lag_s
    drag = s.vehicle.linear_drag / s.vehicle.mass
    for r in (x, y, z):
        assert r.drag == pytest.approx(drag, rel=0.5)


def test_the_sampled_plant_is_the_fitted_model_at_every_sample():
    r = vehicle_response.AccelerationResponse(0.0653, 12.9, 0.79, 0.15, 0.0)
    A, B, C, _ = r.plant(0.01)
    state, velocity = np.zeros(A.shape[0]), []
    for _ in range(150):
        velocity.append((C @ state)[1])
        state = A @ state + B[:, 0]
    t = np.arange(150) * 0.01
    assert np.allclose(velocity, vehicle_response.step_velocity(t, r.delay_s, 12.9, 0.79, 0.15),
                       atol=1e-12)


def test_the_response_is_identified_once_per_vehicle():
    s = load_scenario(CASE_III)
    first = vehicle_response.acceleration_response(s)
    started = time.perf_counter()
    again = vehicle_response.acceleration_response(s.model_copy(update={"duration": 5.0}))
    assert again is first and time.perf_counter() - started < 0.05
    heavier = s.model_copy(update={"vehicle": s.vehicle.model_copy(update={"linear_drag": 0.6})})
    assert vehicle_response.acceleration_response(heavier)[0].drag > first[0].drag


def test_a_study_over_seeds_checks_its_configuration_once(monkeypatch):
    """The refusal's verdict is the configuration's: every seed of a study gets the first seed's,
    and the sampled loop is analysed once (the seed study and campaigns check thousands)."""
    analysed = []
    linear = stability._linear_refusal
    monkeypatch.setattr(stability, "_linear_refusal", lambda s, law: analysed.append(s.seed) or linear(s, law))
    stability._sampled_verdict.cache_clear()
    s = load_scenario(CASE_III)
    faster = s.model_copy(update={"controller": s.controller.model_copy(
        update={"disturbance_learning_rates": (3.0, 3.0, 3.0)})})
    first = stability.sampled_refusal(faster)
    once = len(analysed)  # the configuration, and what identifying its vehicle flew
    verdicts = {stability.sampled_refusal(faster.model_copy(update={"seed": seed})) for seed in range(2, 7)}
    assert first is not None and verdicts == {first}
    assert len(analysed) == once
    assert stability.sampled_refusal(s) is None  # another configuration, its own verdict


def test_the_refusal_accepts_nothing_that_then_loses_the_trajectory():
    """Six random variants of Case III (gains x0.8-1.25, e2' filter 0.03-0.08 s, alpha_d
    0.5-1.5 times the predicted boundary): none that the refusal accepts loses the trajectory,
    and every one beyond 1.2 times the boundary is refused and loses it."""
    rows = onset.refusal_against_flights(load_scenario(CASE_III), 6, seed=3)
    assert all(not r["lost"] for r in rows if not r["refused"]), rows
    assert all(r["refused"] and r["lost"] for r in rows if r["factor"] > 1.2), rows
    assert any(not r["refused"] for r in rows) and any(r["factor"] > 1.2 for r in rows)


@pytest.mark.parametrize("name", ["case_I_mass", "case_II_ground_effect", "case_III_wind"])
def test_the_predicted_boundary_is_within_a_quarter_of_the_flown_onset(name):
    s = load_scenario(SCENARIOS + name + ".toml")
    predicted = min(stability.alpha_d_boundary(s, axis) for axis in range(3))
    flown = onset.flown_onset(s, None, start=predicted)
    assert predicted == pytest.approx(flown, rel=0.25)


def _calibrated(name: str, rates=None):
    from slflc.scenario.files import parse_scenario

    s = load_scenario(SCENARIOS + name + ".toml", sampled_check=False)
    data = s.model_dump(exclude_unset=True)
    data["vehicle_model"] = "calibrated"
    if rates is not None:
        data.setdefault("controller", {})["disturbance_learning_rates"] = rates
    return parse_scenario(data, name, sampled_check=False)


def test_on_the_noisy_vehicle_the_refusal_flies_what_the_linear_loop_cannot_see():
    """On the calibrated vehicle the sampled loop puts Case III's z boundary near 8, yet alpha_d
    = 5 on z loses the trajectory on every noise seed (the learnt gains drift with the noise):
    the refusal's flights refuse it, naming the key, while the paper's rates still fly."""
    s = _calibrated("case_III_wind", [0.4, 0.4, 5.0])
    assert stability.alpha_d_boundary(s, 2) > 6.0  # the linear loop alone would accept 5
    flown = [onset.loses_the_trajectory(onset.with_alpha_d(s, 5.0, 2).model_copy(update={"seed": k}))
             for k in (101, 102, 103)]
    assert all(flown)  # on seeds the refusal does not fly, it is lost
    reason = stability.sampled_refusal(s)
    assert reason is not None and reason.startswith("controller (sl_flc): flown as given")
    assert "10 of 10 seeds strayed more than 0.5 m from the trajectory" in reason
    assert stability.sampled_refusal(_calibrated("case_III_wind")) is None
    # the idealised vehicle adds no noise: nothing is flown for it
    assert not stability.noisier_than_idealised(load_scenario(CASE_III, sampled_check=False))


def test_the_flights_guard_the_gain_learning_rates_and_sensor_noise_too():
    """Eq. 17's learning rates five times the paper's stray on the calibrated vehicle (the gains
    drift with the noise), and so does the idealised vehicle with 5 cm of motion-capture noise:
    both are flown and refused, each naming what it blames."""
    from slflc.scenario.files import parse_scenario

    s = _calibrated("case_III_wind")
    c = s.controller
    fast = s.model_copy(update={"controller": c.model_copy(update={
        key: tuple(5 * a for a in getattr(c, key))
        for key in ("position_learning_rates", "velocity_learning_rates")})})
    flown = flight.simulate_many([(onset.with_alpha_d(fast, list(c.disturbance_learning_rates)),
                                   "sl_flc", k) for k in range(101, 141)])
    # on seeds the refusal does not fly, some lose the trajectory (a few in a hundred)
    assert any(flight.metrics(r)["max_euclidean_error_m"] > onset.LOST for r in flown)
    reason = stability.sampled_refusal(fast)
    assert reason is not None and reason.startswith("controller (sl_flc): flown as given")
    assert "position_, velocity_learning_rates" in reason
    data = load_scenario(CASE_III, sampled_check=False).model_dump(exclude_unset=True)
    data.setdefault("sensors", {})["position_noise"] = 0.05
    noisy = parse_scenario(data, "noisy", sampled_check=False)
    assert stability.noisier_than_idealised(noisy)
    assert onset.loses_the_trajectory(onset.with_alpha_d(noisy, list(noisy.controller.disturbance_learning_rates)))
    assert stability.sampled_refusal(noisy) is not None


def test_on_the_noisy_vehicle_the_refusal_accepts_nothing_that_then_loses_the_trajectory():
    """Eight random variants of the calibrated Case III, each axis' alpha_d 0.1-0.5 times its own
    predicted boundary (z's boundary there is 2-3 times too high): none that the refusal accepts
    loses the trajectory on noise seeds the refusal does not fly; some are accepted, some not."""
    rows = onset.refusal_against_flights(_calibrated("case_III_wind"), 8, seed=4,
                                         flight_seeds=(101, 102, 103), per_axis=True, factors=(0.1, 0.5))
    assert all(not r["lost"] for r in rows if not r["refused"]), rows
    assert any(r["refused"] for r in rows) and any(not r["refused"] for r in rows), rows
