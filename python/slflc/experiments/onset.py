"""Where a scenario flown by SL-FLC first loses its trajectory as the disturbance learning rate
alpha_d grows: the flown onset that the sampled-loop analysis predicts
(:func:`slflc.scenario.stability.analyze`'s ``predicted_alpha_d``), found by flying."""

from __future__ import annotations

import math

import numpy as np

from slflc.scenario import stability
from slflc.scenario.files import parse_scenario
from slflc.scenario.schema import Scenario
from slflc.sim import flight

LOST = stability.LOST  # a flight whose largest Euclidean error exceeds this has lost the trajectory (m)


def with_alpha_d(scenario: Scenario, alpha_d, axis: int | None = None) -> Scenario:
    """``scenario`` flown by SL-FLC alone with alpha_d on ``axis`` (None: every axis; a triple:
    each axis its own), nothing refused (allow_unstable)."""
    data = scenario.model_dump()
    rates = list(data["controller"]["disturbance_learning_rates"])
    given = alpha_d if isinstance(alpha_d, (tuple, list)) else [alpha_d] * 3
    for i in range(3) if axis is None else (axis,):
        rates[i] = float(given[i])
    data["controller"].update(disturbance_learning_rates=tuple(rates), allow_unstable=True)
    data["controllers"] = ["sl_flc"]
    return parse_scenario(data, scenario.name)


def loses_the_trajectory(scenario: Scenario) -> bool:
    """Whether SL-FLC flying ``scenario`` ends early or strays more than LOST from the reference."""
    r = flight.simulate(scenario, "sl_flc")
    return (not r.completed) or flight.metrics(r)["max_euclidean_error_m"] > LOST


def flown_onset(scenario: Scenario, axis: int | None = None, start: float | None = None,
                rel_tol: float = 0.02, upper: float = 64.0) -> float | None:
    """The smallest alpha_d (on ``axis``, or on every axis for None) from which ``scenario``
    flown by SL-FLC loses the trajectory (:func:`loses_the_trajectory`), to ``rel_tol``: doubled
    or halved from ``start`` (default: the scenario's rate) to a bracket, then bisected
    geometrically. None when nothing up to ``upper`` loses it. (Taken as monotone in alpha_d.)"""
    rates = scenario.controller.disturbance_learning_rates
    a = start if start is not None else max(rates if axis is None else (rates[axis],))
    a = max(float(a), 1e-3)

    def lost(alpha):
        return loses_the_trajectory(with_alpha_d(scenario, alpha, axis))

    if lost(a):
        hi = a
        while lost(lo := hi / 2.0):
            hi = lo
            if hi < 1e-3:
                return hi
    else:
        lo = a
        while not lost(hi := lo * 2.0):
            lo = hi
            if lo > upper:
                return None
    while hi / lo - 1.0 > rel_tol:
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if lost(mid) else (mid, hi)
    return hi


def random_configurations(base: Scenario, count: int, seed: int, factors=(0.5, 1.5),
                          gains=(0.8, 1.25), filter_tau=(0.03, 0.08), per_axis: bool = False,
                          learning=(1.0, 1.0)):
    """``count`` random variants of ``base``: its desired and initial position gains scaled by
    one factor and its velocity gains by another (each log-uniform in ``gains``), the e2'
    filter's time constant uniform in ``filter_tau``, and alpha_d (every axis) a factor uniform
    in ``factors`` of the smallest boundary the analysis predicts for the variant, or with
    ``per_axis`` each axis' alpha_d its own such factor of its own axis' boundary (at most 50);
    the gain learning rates (position and velocity, eq. 17) scaled by a factor log-uniform in
    ``learning`` (drawn only when it is not (1, 1), so that other draws stay as they were).
    Yields (variant, factor, predicted boundary): with ``per_axis``, the largest factor and its
    axis' boundary."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        kp, kv = np.exp(rng.uniform(*np.log(gains), size=2))
        data = base.model_dump()
        c = data["controller"]
        for key, k in (("position_gains_desired", kp), ("position_gains_initial", kp),
                       ("velocity_gains_desired", kv), ("velocity_gains_initial", kv)):
            c[key] = tuple(float(k * g) for g in c[key])
        c["acceleration_filter_tau"] = float(rng.uniform(*filter_tau))
        if tuple(learning) != (1.0, 1.0):
            k = float(np.exp(rng.uniform(*np.log(learning))))
            for key in ("position_learning_rates", "velocity_learning_rates"):
                c[key] = tuple(float(k * a) for a in c[key])
        c["allow_unstable"] = True
        variant = parse_scenario(data, base.name)
        bounds = [min(stability.alpha_d_boundary(variant, axis), 50.0) for axis in range(3)]
        if per_axis:
            f = rng.uniform(*factors, size=3)
            worst = int(np.argmax(f))
            yield (with_alpha_d(variant, [float(fi * b) for fi, b in zip(f, bounds)]),
                   float(f[worst]), bounds[worst])
        else:
            factor = float(rng.uniform(*factors))
            yield with_alpha_d(variant, factor * min(bounds)), factor, min(bounds)


def refusal_against_flights(base: Scenario, count: int, seed: int, flight_seeds=(None,),
                            **ranges) -> list[dict]:
    """For each of :func:`random_configurations`: whether the pre-flight check refuses it (the
    sampled loop with the vehicle's identified response, and on a noisy vehicle its flights:
    :func:`slflc.scenario.stability.sampled_refusal`), and whether it then loses the trajectory
    in flight on any of the noise seeds ``flight_seeds`` (None: the scenario's own)."""
    rows = []
    for variant, factor, predicted in random_configurations(base, count, seed, **ranges):
        c = variant.controller
        checked = variant.model_copy(update={"controller": c.model_copy(update={"allow_unstable": False})})
        flown = flight.simulate_many([(variant, "sl_flc", k) for k in flight_seeds])
        lost = [r for r in flown if (not r.completed) or flight.metrics(r)["max_euclidean_error_m"] > LOST]
        rows.append({"factor": factor, "predicted_alpha_d": predicted,
                     "alpha_d": c.disturbance_learning_rates,
                     "acceleration_filter_tau": c.acceleration_filter_tau,
                     "position_gains_desired": c.position_gains_desired,
                     "position_learning_rates": c.position_learning_rates,
                     "refused": stability.sampled_refusal(checked) is not None,
                     "lost": bool(lost), "status": (lost or flown)[0].status})
    return rows
