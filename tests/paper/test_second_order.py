"""Section IV: what the theory predicts for each law on the plant of eq. 33."""

import numpy as np
import pytest

from slflc.paper.second_order import CONTROLLERS, SecondOrderStudy, run_study, simulate, summarize


@pytest.fixture(scope="module")
def paper():
    return run_study()


@pytest.fixture(scope="module")
def long_runs():
    """Long enough for the slow FLC-I integrator to settle."""
    return run_study(SecondOrderStudy(duration=20.0))


def test_every_run_completes(paper):
    assert all(r.completed for r in paper.values())


def test_flc_settles_at_d_over_k1(long_runs):
    # e2' + k2 e2 + k1 e1 = -d (eq. 6) at rest: x1 = d / k1 = 5 / 25 (+ the x1^2 term)
    assert long_runs["flc"].state("x1")[-1] == pytest.approx(0.2, rel=0.01)


def test_flc_i_settles_at_zero_with_overshoot(long_runs, paper):
    x1 = long_runs["flc_i"].state("x1")
    assert abs(x1[-1]) < 1e-3
    assert x1.min() < -0.5  # overshoots the origin (Remark 3)
    # and settles later than NCP: |x1| > 0.05 long after NCP is within 0.05
    ncp = paper["ncp"]
    t_ncp = ncp.time[np.nonzero(np.abs(ncp.state("x1")) > 0.05)[0][-1]]
    r = long_runs["flc_i"]
    t_flc_i = r.time[np.nonzero(np.abs(r.state("x1")) > 0.05)[0][-1]]
    assert t_flc_i > 2 * t_ncp


def test_sl_flc_learns_the_disturbance(paper):
    sl = paper["sl_flc"]
    assert sl.disturbance_estimate[0, -1] == pytest.approx(5.0, rel=0.01)
    assert abs(sl.state("x1")[-1]) < 0.01


def test_sl_flc_gains_converge_to_finite_values(paper):
    sl = paper["sl_flc"]
    k = sl.gains
    assert np.all(np.isfinite(k))
    tail = sl.time > 4.0
    assert np.ptp(k[:, tail], axis=1).max() < 0.01 * np.abs(k[:, -1]).min()


def test_sl_flc_stays_closest_to_nominal(paper):
    s = summarize(paper)
    assert s["sl_flc"]["rms_deviation_from_ncp"] < s["flc"]["rms_deviation_from_ncp"]
    assert s["sl_flc"]["rms_deviation_from_ncp"] < s["flc_i"]["rms_deviation_from_ncp"]


def test_sl_flc_reproduces_ncp_without_disturbance():
    study = SecondOrderStudy(w=0.0, delta_gain=0.0, k1_initial=25.0, k2_initial=10.0)
    sl, ncp = simulate(study, "sl_flc"), simulate(study, "ncp")
    deviation = np.sqrt(np.mean((sl.state("x1") - ncp.state("x1")) ** 2))
    assert deviation < 0.02 * abs(study.x1_0)
    assert abs(sl.disturbance_estimate[0, -1]) < 0.01
    assert abs(sl.state("x1")[-1]) < 1e-3


def test_learning_approaches_nominal_as_the_sample_time_shrinks():
    coarse = summarize(run_study(SecondOrderStudy()))["sl_flc"]["rms_deviation_from_ncp"]
    fine = summarize(run_study(SecondOrderStudy(sample_time=0.001)))["sl_flc"]
    assert fine["rms_deviation_from_ncp"] < 0.5 * coarse


def test_summary_has_the_fields_of_summary_json(paper):
    s = summarize(paper)
    assert set(s) == set(CONTROLLERS)
    for entry in s.values():
        assert {"final_x1", "final_x2", "rms_deviation_from_ncp"} <= set(entry)
    assert {"final_k1", "final_k2", "final_d_hat"} <= set(s["sl_flc"])
    assert s["ncp"]["rms_deviation_from_ncp"] == 0.0


def test_response_to_dataframe_and_parquet(paper, tmp_path):
    r = paper["sl_flc"]
    frame = r.to_dataframe()
    assert list(frame.columns[:5]) == ["time", "x1", "x2", "u", "v"]
    assert len(frame) == 501
    path = r.to_parquet(tmp_path / "sl.parquet")
    import pandas as pd

    back = pd.read_parquet(path)
    np.testing.assert_array_equal(back["d_hat"].to_numpy(), r.disturbance_estimate[0])
