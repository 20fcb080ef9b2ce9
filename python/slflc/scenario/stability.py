"""Stability of SL-FLC per axis: the paper's continuous check and the sampled loop that flies.

For each axis of a scenario this reports

- ``pid``: the PID that SL-FLC is with its gains frozen. Integrating eq. 19 gives
  d_hat = -alpha_d (e2 + k2_des e1 + k1_des integral(e1)) + const, so eq. 10 is
  u_b = b2 e1 + b1 e2 + b3 integral(e1) with b1, b2, b3 of eq. 29: kp = b2, kd = b1, ki = b3;
- ``continuous``: eq. 30's verdict and margin b1 b2 - b3 (a continuous-time, local check);
- ``sampled``: the spectral radius of the loop as the core implements it (the matrices come from
  the core, ``slflc._core.sampled_slflc_loop``: zero-order hold at the controller's sample time,
  forward-Euler learning, the filtered backward difference for e2'), on the double integrator;
- ``sampled_with_lag``: the same with a first-order model of how the vehicle realises the
  commanded acceleration (``slflc._core.acceleration_response_time_constants``), and the loop's
  gain and phase margins there.

Each axis' loop is also available as a python-control ``StateSpace`` (:func:`closed_loop`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from slflc import _core
from slflc.scenario import configuration
from slflc.scenario.schema import Scenario

AXES = ("x", "y", "z")


@dataclass(frozen=True)
class SampledVerdict:
    """The sampled loop's stability: stable when every pole lies inside the unit circle."""

    stable: bool
    spectral_radius: float


@dataclass(frozen=True)
class AxisAnalysis:
    """One axis' stability analysis (see the module's docstring)."""

    axis: str
    pid: dict
    continuous: dict
    sampled: SampledVerdict
    sampled_with_lag: SampledVerdict
    lag_s: float
    margins: dict

    def as_dict(self) -> dict:
        """The analysis as plain values (what ``slflc analyze --json`` prints per axis)."""
        d = asdict(self)
        d.pop("axis")
        return d


def _loop_matrices(p, dt: float, lag: float):
    m = _core.sampled_slflc_loop(p.k1_initial, p.k2_initial, p.k1_des, p.k2_des, p.alpha_d,
                                 p.limits.acceleration_filter_tau, dt, lag)
    plant, controller = [tuple(np.asarray(x, dtype=float) for x in m[part]) for part in ("plant", "controller")]
    if p.alpha_d == 0.0:  # d_hat is not learnt: a constant, decoupled state (eigenvalue 1); drop it
        Ak, Bk, Ck, Dk = controller
        controller = (Ak[:2, :2], Bk[:2], Ck[:, :2], Dk)
    return plant, controller


def closed_loop_matrix(plant, controller) -> np.ndarray:
    """The closed loop's state matrix (plant states, then controller states), v = controller(y)."""
    Ap, Bp, Cp, _ = plant
    Ak, Bk, Ck, Dk = controller
    bv = Bp[:, :1]
    return np.block([[Ap + bv @ Dk @ Cp, bv @ Ck], [Bk @ Cp, Ak]])


def closed_loop(p, dt: float, lag: float = 0.0):
    """The sampled closed loop of one axis from the disturbance d to the position x1, as a
    python-control ``StateSpace`` with sample time ``dt``.

    Parameters
    ----------
    p : slflc._core.SlflcParams
        The axis' SL-FLC parameters (gains frozen at k(0)).
    dt : float
        The controller's sample time (s).
    lag : float
        First-order time constant (s) of the vehicle's response; 0 for none.
    """
    import control

    plant, controller = _loop_matrices(p, dt, lag)
    A = closed_loop_matrix(plant, controller)
    n = plant[0].shape[0]
    B = np.vstack([plant[1][:, 1:2], np.zeros((controller[0].shape[0], 1))])
    C = np.hstack([plant[2][:1], np.zeros((1, controller[0].shape[0]))])
    names = ["x2_prev", "a_prev", "d_hat_prev"][: controller[0].shape[0]]
    return control.StateSpace(A, B, C, np.zeros((1, 1)), dt, inputs=["d"], outputs=["x1"],
                              states=[f"p{i}" for i in range(n)] + names)


def _verdict(p, dt: float, lag: float) -> SampledVerdict:
    plant, controller = _loop_matrices(p, dt, lag)
    A = closed_loop_matrix(plant, controller)
    radius = float(max(abs(np.linalg.eigvals(A))))
    return SampledVerdict(stable=bool(radius < 1.0), spectral_radius=radius)


def _gain_factor_to_instability(plant, controller, upward: bool) -> float | None:
    """The factor on the controller's output at which the closed loop loses stability, above 1
    (``upward``) or below it; None when there is none within a factor of 1000."""
    Ak, Bk, Ck, Dk = controller

    def stable(k):
        return max(abs(np.linalg.eigvals(closed_loop_matrix(plant, (Ak, Bk, k * Ck, k * Dk))))) < 1.0

    inside, outside = (1.0, 1000.0) if upward else (1.0, 1e-3)
    if stable(outside):
        return None
    for _ in range(60):
        mid = math.sqrt(inside * outside)
        inside, outside = (mid, outside) if stable(mid) else (inside, mid)
    return outside


def _margins(p, dt: float, lag: float) -> dict:
    """Margins of the loop broken at the commanded acceleration v: the gain factors (up and down)
    that destabilise the sampled closed loop, and the phase margin at the gain crossover."""
    import control

    plant, controller = _loop_matrices(p, dt, lag)
    (Ap, Bp, Cp, Dp), (Ak, Bk, Ck, Dk) = plant, controller
    open_loop = -(control.StateSpace(Ak, Bk, Ck, Dk, dt) *
                  control.StateSpace(Ap, Bp[:, :1], Cp, Dp[:, :1], dt))
    _, pm, _, _ = control.margin(open_loop)
    return {"gain_margin": _gain_factor_to_instability(plant, controller, True),
            "gain_reduction_margin": _gain_factor_to_instability(plant, controller, False),
            "phase_margin_deg": float(pm) if np.isfinite(pm) else None}


def analyze_params(p, dt: float, lag: float, axis: str = "x") -> AxisAnalysis:
    """The analysis of one axis with SL-FLC parameters ``p`` at sample time ``dt``."""
    b1, b2, b3 = _core.stability_coefficients(p.k1_initial, p.k2_initial, p.k1_des, p.k2_des,
                                              p.alpha_d)
    verdict = _core.stability_verdict(p.k1_initial, p.k2_initial, p.k1_des, p.k2_des, p.alpha_d)
    margin = _core.stability_margin(p.k1_initial, p.k2_initial, p.k1_des, p.k2_des, p.alpha_d)
    if p.alpha_d == 0.0:  # no disturbance learning: s^2 + k2 s + k1, as the core accepts it
        verdict = "stable" if p.k1_initial > 0 and p.k2_initial > 0 else "k1, k2 must be > 0"
    return AxisAnalysis(
        axis=axis,
        pid={"kp": b2, "ki": b3, "kd": b1},
        continuous={"stable": verdict == "stable", "margin": margin, "verdict": verdict},
        sampled=_verdict(p, dt, 0.0),
        sampled_with_lag=(lagged := _verdict(p, dt, lag)),
        lag_s=lag,
        # an unstable loop has no margins (None: shown as "-")
        margins=_margins(p, dt, lag) if lagged.stable else
        {"gain_margin": None, "gain_reduction_margin": None, "phase_margin_deg": None},
    )


def _axes(scenario: Scenario):
    """The controller's sample time, and per axis its name, SL-FLC parameters and response lag."""
    lags = _core.acceleration_response_time_constants(configuration.flight_config(scenario, "flc"))
    return 1.0 / scenario.position_hz, list(zip(AXES, configuration.axis_params(scenario, "sl_flc"), lags))


def analyze(scenario: Scenario) -> dict[str, AxisAnalysis]:
    """SL-FLC's stability on each axis of ``scenario`` (see the module's docstring).

    Returns
    -------
    dict
        ``{"x": AxisAnalysis, "y": ..., "z": ...}``.
    """
    dt, axes = _axes(scenario)
    return {a: analyze_params(p, dt, lag, a) for a, p, lag in axes}


def sampled_refusal(scenario: Scenario, law: str = "sl_flc") -> str | None:
    """Why the scenario's SL-FLC would not fly (its sampled loop with the vehicle's lag is
    unstable on an axis), naming the scenario key; None when it would, or when the scenario sets
    ``allow_unstable``. ``law``: the law named, SL-FLC or pid_equivalent (its frozen-gain PID,
    the same sampled loop). (Whether it flies at all is the caller's: checks.check_law.)"""
    if scenario.controller.allow_unstable:
        return None
    dt, axes = _axes(scenario)
    for axis, p, lag in axes:
        verdict = _verdict(p, dt, lag)
        if not verdict.stable:
            return (f"controller.disturbance_learning_rates ({axis}, {law}): the sampled loop is "
                    f"unstable (spectral radius {verdict.spectral_radius:.4f} >= 1 at dt = {dt:g} s "
                    f"with a {lag:.3f} s response lag); lower the learning rates or gains, or set "
                    "controller.allow_unstable = true")
    return None


def format_analysis(result: dict[str, AxisAnalysis]) -> str:
    """A short table of :func:`analyze`'s result."""
    header = ["axis", "kp", "ki", "kd", "eq. 30", "margin", "sampled", "rho", "with lag", "rho",
              "GM", "PM (deg)"]
    left = {0, 4, 6, 8}  # the words; the numbers align right
    yes = {True: "stable", False: "UNSTABLE"}
    rows = [header]
    for axis, a in result.items():
        gm, pm = a.margins["gain_margin"], a.margins["phase_margin_deg"]
        rows.append([axis, f"{a.pid['kp']:.3f}", f"{a.pid['ki']:.3f}", f"{a.pid['kd']:.3f}",
                     yes[a.continuous['stable']], f"{a.continuous['margin']:.3f}",
                     yes[a.sampled.stable], f"{a.sampled.spectral_radius:.4f}",
                     yes[a.sampled_with_lag.stable], f"{a.sampled_with_lag.spectral_radius:.4f}",
                     f"{gm:.2f}" if gm is not None else "-", f"{pm:.1f}" if pm is not None else "-"])
    # each column as wide as its widest cell, two spaces apart, whatever the gains' size
    widths = [max(len(r[i]) for r in rows) for i in range(len(header))]
    return "\n".join("  ".join(c.ljust(w) if i in left else c.rjust(w)
                               for i, (c, w) in enumerate(zip(r, widths))).rstrip() for r in rows)


def alpha_d_boundary(scenario: Scenario, axis: int = 0, lag: bool = True, upper: float = 50.0) -> float:
    """The smallest disturbance learning rate alpha_d on ``axis`` at which the sampled loop
    (with the vehicle's lag if ``lag``) loses stability, by bisection; inf if none below ``upper``."""
    dt, axes = _axes(scenario)
    _, p, response_lag = axes[axis]

    def unstable(alpha):
        p.alpha_d = alpha  # p is this function's copy of the axis' parameters
        return not _verdict(p, dt, response_lag if lag else 0.0).stable

    lo, hi = 1e-6, upper
    if not unstable(hi):
        return math.inf
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
    return hi
