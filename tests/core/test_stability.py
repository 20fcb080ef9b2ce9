"""Eqs. 28-30: the stability function agrees with the eigenvalues of A(0)."""

import numpy as np

import slflc


def companion(b1, b2, b3):
    """A(0) of eq. 28."""
    return np.array([[0, 1, 0], [0, 0, 1], [-b3, -b2, -b1]], dtype=float)


def test_margin_matches_eigenvalues_on_random_parameters():
    rng = np.random.default_rng(2019)
    disagreements = []
    checked = 0
    for _ in range(3000):
        k1, k2, k1_des, k2_des = rng.uniform(0.05, 30, size=4)
        alpha_d = rng.uniform(0.01, 10)
        b1, b2, b3 = slflc.stability_coefficients(k1, k2, k1_des, k2_des, alpha_d)
        margin = slflc.stability_margin(k1, k2, k1_des, k2_des, alpha_d)
        assert np.isclose(margin, b1 * b2 - b3, rtol=1e-12, atol=1e-9)
        if abs(margin) < 1e-6 * max(1.0, b1 * b2):
            continue  # on the boundary an eigenvalue sits on the imaginary axis
        hurwitz = np.linalg.eigvals(companion(b1, b2, b3)).real.max() < 0
        checked += 1
        if hurwitz != (margin > 0):
            disagreements.append((k1, k2, k1_des, k2_des, alpha_d))
    assert checked >= 1000
    assert not disagreements
    # the sample includes both stable and unstable sets, so the check can fail either way


def test_random_sample_covers_both_verdicts():
    rng = np.random.default_rng(7)
    verdicts = set()
    for _ in range(2000):
        k1, k2, k1_des, k2_des = rng.uniform(0.05, 30, size=4)
        verdicts.add(slflc.stability_verdict(k1, k2, k1_des, k2_des, rng.uniform(0.01, 10)))
    assert "stable" in verdicts and len(verdicts) == 2


def test_section_iv_is_stable():
    assert slflc.stability_verdict(9, 3, 25, 10, 3) == "stable"
    assert slflc.stability_margin(9, 3, 25, 10, 3) == 10 * 9 + (9 + 30 - 25) * 3 + 9 * 3
