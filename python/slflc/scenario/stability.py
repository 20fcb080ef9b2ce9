"""Stability of SL-FLC per axis: the paper's continuous check and the sampled loop that flies.

For each axis of a scenario this reports

- ``pid``: the PID that SL-FLC is with its gains frozen. Integrating eq. 19 gives
  d_hat = -alpha_d (e2 + k2_des e1 + k1_des integral(e1)) + const, so eq. 10 is
  u_b = b2 e1 + b1 e2 + b3 integral(e1) with b1, b2, b3 of eq. 29: kp = b2, kd = b1, ki = b3;
- ``continuous``: eq. 30's verdict and margin b1 b2 - b3 (a continuous-time, local check);
- ``sampled``: the spectral radius of the loop as the core implements it (the matrices come from
  the core, ``slflc._core.sampled_slflc_loop``: zero-order hold at the controller's sample time,
  forward-Euler learning, the filtered backward difference for e2'), on the double integrator;
- ``sampled_with_response``: the same with the vehicle's response from the commanded to the
  measured acceleration, identified on the scenario's simulated vehicle (a delay, a second-order
  lag and drag: :mod:`slflc.scenario.vehicle_response`), and the loop's gain and phase margins
  there;
- ``predicted_alpha_d``: the disturbance learning rate at which that loop loses stability.

A scenario whose loop with the identified response is unstable on an axis is refused
(:func:`sampled_refusal`); on a vehicle noisier than the idealised one, whose noise that linear
loop cannot see, so is one whose short flights of the simulated vehicle stray
(:func:`flown_refusal`).

Each axis' loop is also available as a python-control ``StateSpace`` (:func:`closed_loop`).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from slflc import _core
from slflc.scenario import configuration
from slflc.scenario.schema import Scenario, Sensors
from slflc.scenario.vehicle_response import (SENSOR_NOISE, UNMODELLED_NOISE, AccelerationResponse,
                                             acceleration_response)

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
    sampled_with_response: SampledVerdict
    response: dict
    margins: dict
    predicted_alpha_d: float | None  # where the loop with the response loses stability (None: not below 50)

    def as_dict(self) -> dict:
        """The analysis as plain values (what ``slflc analyze --json`` prints per axis)."""
        d = asdict(self)
        d.pop("axis")
        return d


def _loop_matrices(p, dt: float, response: "AccelerationResponse | float"):
    """The sampled plant and controller of one axis (the controller from the core); the plant is
    the double integrator behind ``response``: an identified AccelerationResponse, or a
    first-order lag in s (0: none)."""
    lag = response if isinstance(response, (int, float)) else 0.0
    m = _core.sampled_slflc_loop(p.k1_initial, p.k2_initial, p.k1_des, p.k2_des, p.alpha_d,
                                 p.limits.acceleration_filter_tau, dt, lag)
    plant, controller = [tuple(np.asarray(x, dtype=float) for x in m[part]) for part in ("plant", "controller")]
    if isinstance(response, AccelerationResponse):
        plant = response.plant(dt)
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


def closed_loop(p, dt: float, lag: "AccelerationResponse | float" = 0.0):
    """The sampled closed loop of one axis from the disturbance d to the position x1, as a
    python-control ``StateSpace`` with sample time ``dt``.

    Parameters
    ----------
    p : slflc._core.SlflcParams
        The axis' SL-FLC parameters (gains frozen at k(0)).
    dt : float
        The controller's sample time (s).
    lag : AccelerationResponse or float
        The vehicle's response (:func:`slflc.scenario.vehicle_response.acceleration_response`),
        or a first-order time constant (s); 0 for none.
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


def _verdict(p, dt: float, lag) -> SampledVerdict:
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


def _margins(p, dt: float, lag) -> dict:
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


def analyze_params(p, dt: float, lag, axis: str = "x") -> AxisAnalysis:
    """The analysis of one axis with SL-FLC parameters ``p`` at sample time ``dt`` and the
    vehicle's response ``lag`` (an AccelerationResponse, or a first-order lag in s)."""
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
        sampled_with_response=(lagged := _verdict(p, dt, lag)),
        response=(lag.as_dict() if isinstance(lag, AccelerationResponse)
                  else {"first_order_lag_s": float(lag), "equivalent_lag_s": float(lag)}),
        # an unstable loop has no margins (None: shown as "-")
        margins=_margins(p, dt, lag) if lagged.stable else
        {"gain_margin": None, "gain_reduction_margin": None, "phase_margin_deg": None},
        predicted_alpha_d=_finite(_params_boundary(p, dt, lag)),
    )


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _params_boundary(p, dt: float, lag, upper: float = 50.0) -> float:
    """The smallest alpha_d at which the sampled loop of ``p`` behind ``lag`` loses stability,
    by bisection; inf if none below ``upper``."""
    given = p.alpha_d

    def unstable(alpha):
        p.alpha_d = alpha
        return not _verdict(p, dt, lag).stable

    try:
        lo, hi = 1e-6, upper
        if not unstable(hi):
            return math.inf
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
        return hi
    finally:
        p.alpha_d = given  # the caller's parameters, as they were


def _axes(scenario: Scenario):
    """The controller's sample time, and per axis its name, SL-FLC parameters and the vehicle's
    identified acceleration response."""
    responses = acceleration_response(scenario)
    return 1.0 / scenario.position_hz, list(zip(AXES, configuration.axis_params(scenario, "sl_flc"), responses))


def analyze(scenario: Scenario) -> dict[str, AxisAnalysis]:
    """SL-FLC's stability on each axis of ``scenario`` (see the module's docstring).

    Returns
    -------
    dict
        ``{"x": AxisAnalysis, "y": ..., "z": ...}``.
    """
    dt, axes = _axes(scenario)
    return {a: analyze_params(p, dt, lag, a) for a, p, lag in axes}


#: the factor on alpha_d up to which the sampled loop with the vehicle's identified response must
#: stay stable for a scenario to fly. Near the predicted boundary the loop is lightly damped and
#: the wind drives it off the trajectory: on 40 random variants of Case III (gains x0.8-1.25, e2'
#: filter 0.03-0.08 s) the flights lost the trajectory from 0.92-1.15 times the predicted
#: boundary, on Case I from 0.96-1.00 and on Case II from 1.21-1.31 (scripts/refusal-against-flights)
ALPHA_D_MARGIN = 1.2


def sampled_refusal(scenario: Scenario, law: str = "sl_flc") -> str | None:
    """Why the scenario's SL-FLC would not fly, naming the scenario key: its sampled loop with
    the vehicle's identified response is unstable on an axis, or loses stability below
    ALPHA_D_MARGIN times its alpha_d, or (on a vehicle noisier than the idealised one) its
    flights, as given or with its learning rates raised, stray (:func:`flown_refusal`); None when
    it would fly, or when the scenario sets ``allow_unstable``. ``law``: the law named, SL-FLC
    or pid_equivalent (its frozen-gain PID, the same sampled loop). (Whether it flies at all is
    the caller's: checks.check_law.)"""
    if scenario.controller.allow_unstable:
        return None
    return _sampled_verdict(_configuration_key(scenario), law)


def _configuration_key(scenario: Scenario) -> str:
    """The scenario as JSON without its seed: what the checks' verdicts depend on (a study
    over seeds checks one configuration once)."""
    key = scenario.model_dump(mode="json")
    key.pop("seed")
    return json.dumps(key, sort_keys=True)


@lru_cache(maxsize=256)
def _sampled_verdict(key: str, law: str) -> str | None:
    scenario = Scenario.model_validate(json.loads(key))
    reason = _linear_refusal(scenario, law)
    return reason if reason is not None else flown_refusal(scenario, law)


def _linear_refusal(scenario: Scenario, law: str) -> str | None:
    dt, axes = _axes(scenario)
    for axis, p, response in axes:
        key = f"controller.disturbance_learning_rates ({axis}, {law})"
        advice = "lower the learning rates or gains, or set controller.allow_unstable = true"
        vehicle = (f"the vehicle's response, a {response.delay_s:.3f} s delay and "
                   f"{response.equivalent_lag_s:.3f} s in all"
                   if isinstance(response, AccelerationResponse) else
                   f"a {response:.3f} s first-order lag (the vehicle cannot hover to be identified)")
        verdict = _verdict(p, dt, response)
        if not verdict.stable:
            return (f"{key}: the sampled loop is unstable (spectral radius "
                    f"{verdict.spectral_radius:.4f} >= 1 at dt = {dt:g} s with {vehicle}); {advice}")
        given = p.alpha_d
        p.alpha_d = given * ALPHA_D_MARGIN
        near = not _verdict(p, dt, response).stable
        p.alpha_d = given
        if near:
            bound = _params_boundary(p, dt, response)
            return (f"{key}: {given:g} is within {ALPHA_D_MARGIN - 1:.0%} of {bound:.3f}, where the "
                    f"sampled loop with {vehicle} loses stability (flights of random variants of "
                    f"Cases I-III lost the trajectory from 0.92 to 1.31 times it); {advice}")
    return None


#: a flight whose largest Euclidean error exceeds this has lost the trajectory (m)
LOST = 1.0
#: the noise seeds on which :func:`flown_refusal` flies the scenario, the factor on the learning
#: rates there, and how far from the trajectory its flights may stray (m): half of LOST, a margin
#: against the rarer seeds that lose it (near the onset a loss is a rare event of the noise)
FLOWN_SEEDS = tuple(range(1, 11))
FLOWN_MARGIN = 1.2
FLOWN_HOLD = 0.5 * LOST
_IDEAL_SENSORS = Sensors()


def noisier_than_idealised(scenario: Scenario) -> bool:
    """Whether the scenario's vehicle is noisier than the idealised one in what the identified
    response leaves out: an [unmodelled] noise key above 0
    (:data:`slflc.scenario.vehicle_response.UNMODELLED_NOISE`: the calibrated vehicle, or one
    identified from a log), or a [sensors] noise key above its default (``SENSOR_NOISE``)."""
    return (any(getattr(scenario.unmodelled, key) > 0.0 for key in UNMODELLED_NOISE) or
            any(getattr(scenario.sensors, key) > getattr(_IDEAL_SENSORS, key) for key in SENSOR_NOISE))


def flown_refusal(scenario: Scenario, law: str = "sl_flc") -> str | None:
    """Why ``law`` (SL-FLC or its PID) would not fly a vehicle noisier than the idealised one
    (:func:`noisier_than_idealised`): flown on each of FLOWN_SEEDS as given, with FLOWN_MARGIN
    times one axis' disturbance learning rate (each axis in turn), or with FLOWN_MARGIN times
    its gain learning rates (eq. 17's, position and velocity, every axis), a flight ends early
    or strays more than FLOWN_HOLD from the trajectory; None when every flight holds, or when
    the vehicle is not noisier.

    The sampled loop is linear about a hover without noise. On a noisy vehicle the learnt gains
    drift with the noise (eq. 17) and the noise meets the tilt and thrust limits, which it does
    not see: on the calibrated vehicle's Case III it puts z's boundary at 8.08 while flights lose
    the trajectory from 3.5 (3 of 10 seeds; 10 of 10 at 5.0). Short flights of the simulated
    vehicle do see it; they cost about 10 ms each, and the verdict is cached per configuration.
    A flight check is a sample: a configuration it accepts can still lose the trajectory on a
    rare seed, which the margins (on the rates and on the distance) make rarer."""
    if not noisier_than_idealised(scenario):
        return None
    return _flown_verdict(_configuration_key(scenario), law)


def _raised(scenario: Scenario, what: int | str | None) -> Scenario:
    """``scenario`` as given (None), with FLOWN_MARGIN times its disturbance learning rate on
    axis ``what``, or (``"gains"``) times its position and velocity learning rates."""
    if what is None:
        return scenario
    c = scenario.controller
    if what == "gains":
        update = {key: tuple(FLOWN_MARGIN * a for a in getattr(c, key))
                  for key in ("position_learning_rates", "velocity_learning_rates")}
    else:
        rates = list(c.disturbance_learning_rates)
        rates[what] *= FLOWN_MARGIN
        update = {"disturbance_learning_rates": tuple(rates)}
    return scenario.model_copy(update={"controller": c.model_copy(update=update)})


#: what _how_lost reads of a flight's record (the flights record nothing else)
_HOLD_COLUMNS = ["time", *AXES, *(f"{a}_ref" for a in AXES)]


def _how_lost(run: dict) -> str | None:
    """How a flight of the core left FLOWN_HOLD of the trajectory (its exit status, or how far
    it strayed and from when); None if it held."""
    if run["exit"] != _core.ExitStatus.completed:
        return run["exit_status"]
    columns = run["columns"]
    error = np.vstack([columns[f"{a}_ref"] - columns[a] for a in AXES])
    distance = np.sqrt((error ** 2).sum(axis=0))
    if distance.max() <= FLOWN_HOLD:
        return None
    i = int(np.argmax(distance > FLOWN_HOLD))
    return f"{distance.max():.2f} m from the trajectory, {FLOWN_HOLD:g} m from t = {columns['time'][i]:.1f} s"


#: what each set of flights raised: the key a refusal names, and how it says what was flown
_RAISED = {None: ("controller ({law})", "flown as given"),
           0: ("controller.disturbance_learning_rates (x, {law})", "flown with {m:g} times x's"),
           1: ("controller.disturbance_learning_rates (y, {law})", "flown with {m:g} times y's"),
           2: ("controller.disturbance_learning_rates (z, {law})", "flown with {m:g} times z's"),
           "gains": ("controller.position_learning_rates and velocity_learning_rates ({law})",
                     "flown with {m:g} times the gain learning rates")}


@lru_cache(maxsize=128)
def _flown_verdict(key: str, law: str) -> str | None:
    scenario = Scenario.model_validate(json.loads(key))
    flights = [(what, seed) for what in _RAISED for seed in FLOWN_SEEDS]
    configs = [configuration.flight_config(_raised(scenario, what), law, seed) for what, seed in flights]
    lost: dict = {}  # what was raised -> [(seed, how), ...]
    for (what, seed), run in zip(flights, _core.simulate_many(configs, 0, _HOLD_COLUMNS)):
        if run["exit"] == _core.ExitStatus.invalid_configuration:
            return f"controller: {run['exit_status']}"
        how = _how_lost(run)
        if how is not None:
            lost.setdefault(what, []).append((seed, how))
    if not lost:
        return None
    # as given if that strays, else the raise that strays on the most seeds, the others beside it
    what = None if None in lost else max(lost, key=lambda w: len(lost[w]))
    (seed, how), count = lost[what][0], f"{len(lost[what])} of {len(FLOWN_SEEDS)} seeds"
    named, flown = (t.format(law=law, m=FLOWN_MARGIN) for t in _RAISED[what])
    others = [f"{_RAISED[w][1].format(m=FLOWN_MARGIN).removeprefix('flown ')} on {len(lost[w])}"
              for w in _RAISED if w in lost and w != what and w is not None]
    also = f"; it strayed also {', '.join(others)}" if what is not None and others else ""
    return (f"{named}: {flown} on the simulated vehicle with its noise, {count} strayed more than "
            f"{FLOWN_HOLD:g} m from the trajectory (seed {seed}: {how}{also}); lower the learning "
            f"rates (disturbance_, position_, velocity_learning_rates) or gains, or set "
            f"controller.allow_unstable = true")


def format_analysis(result: dict[str, AxisAnalysis], flown: dict | None = None) -> str:
    """A short table of :func:`analyze`'s result; ``flown``: each axis' flown onset of
    alpha_d (None: not flown), printed beside the predicted boundary."""
    header = ["axis", "kp", "ki", "kd", "eq. 30", "margin", "sampled", "rho", "vehicle", "rho",
              "GM", "PM (deg)", "alpha_d bound", "flown"]
    left = {0, 4, 6, 8}  # the words; the numbers align right
    yes = {True: "stable", False: "UNSTABLE"}
    number = lambda v, f: format(v, f) if v is not None else "-"  # noqa: E731
    rows = [header]
    for axis, a in result.items():
        gm, pm = a.margins["gain_margin"], a.margins["phase_margin_deg"]
        rows.append([axis, f"{a.pid['kp']:.3f}", f"{a.pid['ki']:.3f}", f"{a.pid['kd']:.3f}",
                     yes[a.continuous['stable']], f"{a.continuous['margin']:.3f}",
                     yes[a.sampled.stable], f"{a.sampled.spectral_radius:.4f}",
                     yes[a.sampled_with_response.stable],
                     f"{a.sampled_with_response.spectral_radius:.4f}",
                     number(gm, ".2f"), number(pm, ".1f"), number(a.predicted_alpha_d, ".3f"),
                     number((flown or {}).get(axis), ".3f")])
    # each column as wide as its widest cell, two spaces apart, whatever the gains' size
    widths = [max(len(r[i]) for r in rows) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) if i in left else c.rjust(w)
                       for i, (c, w) in enumerate(zip(r, widths))).rstrip() for r in rows]

    def described(r: dict) -> str:
        if "delay_s" not in r:
            return f"a {r['first_order_lag_s']:.3f} s first-order lag (not identified: no hover)"
        return (f"{r['delay_s']:.3f} s, {r['natural_frequency']:.1f} rad/s, {r['damping']:.2f}, "
                f"{r['drag']:.3f} /s")

    lines.append("vehicle: the sampled loop with the response identified on the simulated vehicle "
                 "(delay L, wn, zeta, drag c per axis: " +
                 "; ".join(f"{axis} {described(a.response)}" for axis, a in result.items()) + ")")
    if flown is not None:
        lines.append("alpha_d bound: where that loop loses stability; flown: where the scenario, "
                     "flown with that axis' alpha_d, first loses the trajectory")
    return "\n".join(lines)


def alpha_d_boundary(scenario: Scenario, axis: int = 0, vehicle: bool = True, upper: float = 50.0) -> float:
    """The smallest disturbance learning rate alpha_d on ``axis`` at which the sampled loop
    (behind the vehicle's identified response if ``vehicle``, else on the double integrator)
    loses stability, by bisection; inf if none below ``upper``."""
    dt, axes = _axes(scenario)
    _, p, response = axes[axis]
    return _params_boundary(p, dt, response if vehicle else 0.0, upper)
