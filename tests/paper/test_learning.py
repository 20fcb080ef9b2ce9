"""Long flights against the learning: what the paper's rules do over an hour, and that the
robust preset keeps every gain bounded without costing tracking accuracy."""

from __future__ import annotations

import numpy as np
import pytest

import slflc
from slflc.sim import flight
from slflc.scenario.files import load_scenario, parse_scenario

SCENARIOS = "python/slflc/scenarios"


def flown(case: str, learning: str, duration: float | None = None, noise: float | None = None):
    data = load_scenario(f"{SCENARIOS}/{case}.toml").model_dump()
    data["controller"]["robust_learning"] = learning == "robust"
    data["controllers"] = ["sl_flc"]
    if duration is not None:
        data["duration"] = duration
    if noise is not None:
        # the study flies what the pre-flight refusal would refuse: with 5 mm of noise the
        # paper's learning drifts off the trajectory over the hour (which is the point)
        data["sensors"]["position_noise"] = noise
        data["controller"]["allow_unstable"] = True
    s = parse_scenario(data)
    return s, flight.simulate(s, "sl_flc")


def preset_bounds(s):
    """The robust preset's projection bounds of the gains, rows k_x..k_w as Response.gains."""
    c = s.controller
    lo = np.concatenate([np.multiply(c.position_gains_initial, 0.5), np.multiply(c.velocity_gains_initial, 0.5)])
    hi = np.concatenate([np.multiply(c.position_gains_desired, 2.0), np.multiply(c.velocity_gains_desired, 2.0)])
    return lo[:, None], hi[:, None]


@pytest.fixture(scope="module")
def hour():
    """Case III for one simulated hour, with the paper's learning and the robust preset, with
    the default sub-millimetre and with 5 mm motion-capture noise."""
    return {(learning, noise): flown("case_III_wind", learning, 3600.0, noise)
            for learning in ("paper", "robust") for noise in (None, 0.005)}


@pytest.mark.slow
def test_the_paper_s_learning_drifts_over_an_hour(hour):
    """A property of the method: the velocity gains keep rising (k_u 3.80 -> about 5.2), and with
    5 mm of noise they grow by two orders of magnitude and the error multiplies."""
    _, r = hour[("paper", None)]
    k_u = r.gains[3]
    third = len(k_u) // 3
    assert k_u[0] < k_u[third] < k_u[2 * third] < k_u[-1]
    assert k_u[-1] - k_u[0] > 1.0
    _, noisy = hour[("paper", 0.005)]
    assert noisy.gains[3, -1] > 50.0
    assert flight.metrics(noisy)["mean_euclidean_error_m"] > 0.3


@pytest.mark.slow
def test_the_robust_preset_keeps_every_gain_bounded_over_an_hour(hour):
    for noise in (None, 0.005):
        s, r = hour[("robust", noise)]
        assert r.completed
        lo, hi = preset_bounds(s)
        assert np.all(r.gains >= lo - 1e-12) and np.all(r.gains <= hi + 1e-12)
        assert np.all(np.abs(r.disturbance_estimate) <= 0.5 * slflc._core.standard_gravity + 1e-12)
    s, quiet = hour[("robust", None)]
    assert np.abs(quiet.gains - quiet.gains[:, :1]).max() < 0.1  # leakage: 100 s time constant
    _, noisy = hour[("robust", 0.005)]
    assert flight.metrics(noisy)["mean_euclidean_error_m"] < 0.5 * flight.metrics(hour[("paper", 0.005)][1])["mean_euclidean_error_m"]


@pytest.mark.parametrize("case", ["case_I_mass", "case_II_ground_effect", "case_III_wind"])
def test_the_robust_preset_tracks_within_5_percent_of_the_paper_s_mode(case):
    paper = flight.metrics(flown(case, "paper")[1])["mean_euclidean_error_m"]
    robust = flight.metrics(flown(case, "robust")[1])["mean_euclidean_error_m"]
    assert robust <= 1.05 * paper


def saturated(params, seconds=600.0, dt=0.01):
    """One axis held at e1 = 10 m with its command saturated at +-1 m/s^2."""
    limits = params.limits
    limits.command_min, limits.command_max = -1.0, 1.0
    params.limits = limits
    axis = slflc._core.SlflcAxis(params)
    for _ in range(int(seconds / dt)):
        axis.step(position=-10.0, velocity=0.0, dt=dt)
    return axis


def test_saturation_for_ten_minutes_leaves_the_robust_gains_bounded():
    readme = dict(k1_des=25, k2_des=10, k1_initial=9, k2_initial=3, alpha1=0.75, alpha2=0.75,
                  alpha_d=3)
    paper = saturated(slflc.make_params("sl_flc", readme))
    assert paper.k1 > 1e5  # eq. 17 integrates c e1 = (k1_des e1) e1 without bound
    robust = saturated(slflc._core.robust_learning(slflc.make_params("sl_flc", readme)))
    assert 4.5 <= robust.k1 <= 50.0 and 1.5 <= robust.k2 <= 20.0
    assert abs(robust.disturbance_estimate) <= 0.5 * slflc._core.standard_gravity


def test_the_largest_leakages_do_not_destabilise_the_step():
    """Leakage and e-modification are stepped exactly, so their largest declared values fly,
    even at the slowest controller rate."""
    for controller in ({"e_modification": (1000.0,) * 3}, {"gain_leakage": (100.0,) * 3},
                       {"disturbance_leakage": (100.0,) * 3}):
        data = {"duration": 5.0, "position_hz": 10.0, "trajectory": {"kind": "hover"},
                "controllers": ["sl_flc"], "controller": controller}
        r = flight.simulate(parse_scenario(data), "sl_flc")
        assert r.completed and np.all(np.isfinite(r.gains)), controller


def test_remark_12_s_sweep_counts_each_seed_and_never_averages_a_lost_flight_as_held():
    """alpha_d = 0.4 (the paper's, eq. 56) holds Case III on every seed; 3.0, beyond the
    sampled loop's boundary of about 2.2, loses it on every seed: the sweep says so per seed,
    and the "best" rate it reports is one that held."""
    from slflc.paper import learning
    from slflc.report import prose

    rows = learning.alpha_d_sweep((0.4, 3.0), seeds=(1, 2, 3))
    held, lost = rows
    assert (held["lost_seeds"], held["seeds"], held["status"]) == (0, 3, "completed")
    assert held["ci95"][0] <= held["mean_euclidean_error_m"] <= held["ci95"][1]
    assert lost["lost_seeds"] == 3 and lost["lost"]
    text = prose.alpha_d_sentence(rows, {"paper_alpha_d": 0.4})
    assert "flies best at alpha_d = 0.4" in text and "From alpha_d = 3 the vehicle loses" in text
