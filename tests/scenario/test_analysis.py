"""The stability analysis against the loop that flies: the sampled model's matrices come from the
core and must reproduce the core's own closed loop step for step; its boundary must separate
configurations that converge in simulation from those that diverge."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import warnings

import numpy as np
import pytest

from slflc import _core
from slflc.scenario import stability
from slflc.sim import flight
from slflc.scenario import checks
from slflc.scenario import configuration, vehicle_response
from slflc.core.laws import make_params
from slflc.scenario.schema import Scenario, ScenarioError
from slflc.scenario.files import load_scenario, parse_scenario

CASE_III = "python/slflc/scenarios/case_III_wind.toml"


def section_iv(alpha_d: float, tau: float = 0.0):
    """Section IV's SL-FLC with its gains frozen (alpha_1 = alpha_2 = 0)."""
    return make_params("sl_flc", k1_des=25, k2_des=10, k1_initial=9, k2_initial=3, alpha1=0,
                       alpha2=0, alpha_d=alpha_d, acceleration_filter_tau=tau)


def test_the_sampled_model_is_the_core_s_closed_loop_step_for_step():
    """On the eq. 33 plant with Delta = 0 and a constant w, near the origin (where the x2^3 that
    the held input cancels only at each sample's start is negligible, so the plant is the double
    integrator), the model's x1 equals the C++ simulation's over 300 steps."""
    p, dt, w = section_iv(3.0), 0.01, 2e-3
    run = _core.simulate_second_order(p, delta_gain=0.0, w=w, x1_0=1e-3, x2_0=0.0, duration=3.0,
                                      sample_time=dt, substeps=10)
    plant, controller = stability._loop_matrices(p, dt, 0.0)
    A = stability.closed_loop_matrix(plant, controller)
    B = np.concatenate([plant[1][:, 1], np.zeros(3)])
    # after the first step (which learns nothing): x1, x2, x2[k-1] = x2(0), a (unused: tau = 0), d_hat(0)
    state = np.array([run["x1"][1], run["x2"][1], run["x2"][0], 0.0, 0.0])
    for k in range(1, len(run["x1"]) - 1):
        assert state[0] == pytest.approx(run["x1"][k], abs=1e-6 * 1e-3), k
        state = A @ state + B * w


def test_eq_30_misses_the_sampled_boundary_that_the_model_finds():
    """Eq. 30 calls Section IV's SL-FLC stable for any alpha_d; sampled at 10 ms with the raw
    difference it is stable to alpha_d dt = 1.88 and no further, as the simulation shows."""
    dt = 0.01
    radius = {a: stability._verdict(section_iv(a), dt, 0.0).spectral_radius for a in (180.0, 195.0)}
    assert radius[180.0] < 1.0 < radius[195.0]
    for a in (180.0, 195.0):
        assert _core.stability_verdict(9, 3, 25, 10, a) == "stable"
        run = _core.simulate_second_order(section_iv(a), delta_gain=1.0, w=5.0, x1_0=0.5, x2_0=0.0,
                                          duration=5.0, sample_time=dt, substeps=10)
        tail = np.abs(run["x1"][-50:]).max()
        if radius[a] < 1.0:
            assert run["exit_status"].startswith("completed") and tail < 1e-3
        else:
            assert run["exit_status"].startswith("diverged") or tail > 1.0


def case_iii(alpha_d: float, allow_unstable: bool = False, **extra):
    data = load_scenario(CASE_III).model_dump()
    data["controller"].update(disturbance_learning_rates=(alpha_d,) * 3,
                              allow_unstable=allow_unstable, **extra)
    data.update(controllers=["sl_flc"])
    return data


def test_the_tricopter_refused_by_the_sampled_check_diverges_and_the_paper_s_converges():
    with pytest.raises(ScenarioError, match=r"controller\.disturbance_learning_rates \(x, sl_flc\): "
                                            r"the sampled loop is unstable"):
        parse_scenario(case_iii(6.0))
    refused = flight.simulate(parse_scenario(case_iii(6.0, allow_unstable=True)), "sl_flc")
    assert not refused.completed or flight.metrics(refused)["max_euclidean_error_m"] > 1.0
    paper = flight.simulate(load_scenario(CASE_III), "sl_flc")
    assert paper.completed and flight.metrics(paper)["max_euclidean_error_m"] < 0.3


@pytest.mark.slow
def test_analyze_json_has_the_documented_shape_and_exports_python_control():
    import control

    out = subprocess.run([sys.executable, "-m", "slflc.cli", "analyze", CASE_III, "--json"],
                         capture_output=True, text=True, check=True).stdout
    result = json.loads(out)
    assert set(result) == {"x", "y", "z", "every_axis", "refusal"}
    assert result["refusal"] is None  # Case III as shipped flies
    for axis in (result[a] for a in "xyz"):
        assert set(axis["pid"]) == {"kp", "ki", "kd"}
        assert {"stable", "margin"} <= set(axis["continuous"])
        assert set(axis["sampled"]) == {"stable", "spectral_radius"}
    s = load_scenario(CASE_III)
    p = configuration.axis_params(s, "sl_flc")[0]
    b1, b2, b3 = _core.stability_coefficients(p.k1_initial, p.k2_initial, p.k1_des, p.k2_des, p.alpha_d)
    assert result["x"]["pid"] == {"kp": b2, "ki": b3, "kd": b1}
    response = vehicle_response.acceleration_response(s)[0]
    assert result["x"]["response"]["delay_s"] == response.delay_s
    system = stability.closed_loop(p, 1.0 / s.position_hz, response)
    assert isinstance(system, control.StateSpace) and system.dt == pytest.approx(0.01)
    assert max(abs(system.poles())) == pytest.approx(result["x"]["sampled_with_response"]["spectral_radius"])
    # the predicted boundary beside the flown onset, per axis and on every axis at once
    for axis in ("x", "y", "z"):
        assert result[axis]["predicted_alpha_d"] > 0 and result[axis]["flown_onset_alpha_d"] > 0
    assert set(result["every_axis"]) == {"predicted_alpha_d", "flown_onset_alpha_d"}


def test_alpha_d_zero_is_accepted_by_schema_and_core_alike():
    """alpha_d = 0 learns no disturbance: the loop s^2 + k2 s + k1 is Hurwitz, and both accept it."""
    s = parse_scenario(case_iii(0.0))
    assert flight.simulate(s, "sl_flc").completed


def test_the_sampled_check_follows_the_law_that_flies():
    """Listed or chosen afterwards, SL-FLC with an unstable sampled loop is refused; FLC is not."""
    from slflc.core.errors import InputError

    flc_only = parse_scenario({**case_iii(6.0), "controllers": ["flc"]})
    assert flight.simulate(flc_only, "flc").completed
    with pytest.raises(InputError, match=r"disturbance_learning_rates \(x, sl_flc\): the sampled loop"):
        flight.simulate(flc_only, "sl_flc")
    with pytest.raises(InputError, match="the sampled loop is unstable"):
        checks.position_controller(flc_only, "sl_flc")  # what `slflc fly --controller sl_flc` builds


def test_analyze_analyses_what_would_not_fly(tmp_path):
    bad = tmp_path / "eq30.toml"
    bad.write_text("[controller]\nposition_gains_desired = [4.5, 10000.0, 8.0]\n")
    out = subprocess.run([sys.executable, "-m", "slflc.cli", "analyze", str(bad), "--json",
                          "--no-flights"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["y"]["continuous"]["stable"] is False
    assert result["refusal"].startswith("controller.disturbance_learning_rates (")


def test_pid_equivalent_is_refused_where_sl_flc_is():
    # SL-FLC's frozen-gain PID has SL-FLC's sampled loop: refused on the same axis, naming itself
    from slflc.scenario.schema import ScenarioError
    from slflc.scenario.files import parse_scenario

    with pytest.raises(ScenarioError, match=r"disturbance_learning_rates \(x, pid_equivalent\): the sampled loop"):
        parse_scenario({"controllers": ["pid_equivalent"],
                        "controller": {"disturbance_learning_rates": [50.0, 50.0, 50.0]}})
