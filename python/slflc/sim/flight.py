"""Fly the simulated tricopter: a scenario and a law in, a response with the whole time series out.

The vehicle, the sensors and every control law are the C++ core's (``slflc._core``); this module
only translates a validated :class:`~slflc.scenario.schema.Scenario` into the core's structs.
"""

from __future__ import annotations

import numpy as np

from slflc import _core
from slflc.core.errors import InputError
from slflc.scenario.checks import check_law
from slflc.scenario.configuration import flight_config
from slflc.scenario.schema import Scenario
from slflc.sim.response import Response, ResponseSet

GRAVITY = _core.standard_gravity
POSITION = ("x", "y", "z")
STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz")
INPUT_NAMES = ("roll_cmd", "pitch_cmd", "thrust_cmd")
GAIN_NAMES = ("k_x", "k_y", "k_z", "k_u", "k_v", "k_w")
DISTURBANCE_NAMES = ("d_hat_u", "d_hat_v", "d_hat_w")


REFERENCE_NAMES = ("x_ref", "y_ref", "z_ref")
#: each recorded signal's unit, from the core's flight record
UNITS = {f["name"]: f["unit"] for f in _core.flight_record()}


def response_from_columns(label: str, columns: dict, exit_status: str, status: str | None = None,
                          **info) -> Response:
    """A Response from flight-record columns (simulation and real flights alike).

    ``status`` is the core's ExitStatus name; by default it is read from ``exit_status``'s first
    word (for logs of real flights, which end in words). A block holds the signals of its names
    that ``columns`` has (a flight that recorded only some fields: :func:`simulate_many`'s
    ``columns``)."""
    grouped = set(STATE_NAMES) | set(INPUT_NAMES) | set(GAIN_NAMES) | set(DISTURBANCE_NAMES)
    grouped |= set(REFERENCE_NAMES) | {"time"}
    if status is None:
        status = "completed" if exit_status.startswith("completed") else "failed"
    columns = columns if "time" in columns else {"time": np.empty(0), **columns}  # summary-only
    samples = len(columns["time"])

    def block(names):
        present = tuple(n for n in names if n in columns)
        rows = np.vstack([columns[n] for n in present]) if present else np.empty((0, samples))
        return rows, present

    (states, state_names), (inputs, input_names) = block(STATE_NAMES), block(INPUT_NAMES)
    (gains, gain_names), (disturbance, disturbance_names) = block(GAIN_NAMES), block(DISTURBANCE_NAMES)
    reference, reference_names = block(REFERENCE_NAMES)
    return Response(
        label=label,
        time=columns["time"],
        states=states,
        state_names=state_names,
        inputs=inputs,
        input_names=input_names,
        gains=gains,
        gain_names=gain_names,
        disturbance_estimate=disturbance,
        disturbance_names=disturbance_names,
        reference=reference,
        reference_names=reference_names,
        signals={k: np.asarray(v) for k, v in columns.items() if k not in grouped},
        status=status,
        exit_status=exit_status,
        info=info,
        units=UNITS,
    )


def simulate(scenario: Scenario, law: str, seed: int | None = None) -> Response:
    """Fly ``law`` through ``scenario`` in the C++ simulation.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario (see :func:`slflc.scenario.schema.load_scenario`).
    law : str
        One of :data:`slflc.scenario.schema.LAWS`.
    seed : int, optional
        Overrides the scenario's seed (noise, turbulence).

    Returns
    -------
    Response
        The whole record at the position controller's rate; ``info`` holds the run's counters.
    """
    run = _core.simulate_flight(_checked_config(scenario, law, seed))
    return _response(law, run)


def _checked_config(scenario: Scenario, law: str, seed: int | None):
    """The core's FlightConfig of ``law`` through ``scenario``, or the InputError that refuses it."""
    if not isinstance(scenario, Scenario):
        raise InputError(f"scenario: must be a Scenario (load_scenario() gives one; got "
                         f"{type(scenario).__name__})")
    if seed is not None and not (isinstance(seed, int) and 0 <= seed < 2**63):
        raise InputError(f"seed: must be an integer in [0, 2^63) (got {seed!r})")
    config = flight_config(scenario, law, seed)  # an unknown law is an InputError here
    reason = check_law(scenario, law, config=config)
    if reason is not None:
        raise InputError(f"{scenario.name}: {reason}")
    return config


def _response(law: str, run: dict) -> Response:
    return response_from_columns(
        law, run["columns"], run["exit_status"], status=run["exit"].name,
        rejected_estimates=run["rejected_estimates"], sensor_faults=run["sensor_faults"],
        mixer_saturations=run["mixer_saturations"],
    )


#: the fields :func:`metrics` reads: a flight flown for its metrics alone records only these
METRIC_COLUMNS = ("time", *POSITION, *REFERENCE_NAMES)


def simulate_many(runs, threads: int = 0, columns=True) -> list:
    """Fly each ``(scenario, law)`` or ``(scenario, law, seed)`` of ``runs`` in one call to the
    core, on ``threads`` threads (0: every core) without the GIL.

    ``columns``: the record's fields each flight records: True for all of them, a sequence of
    names with ``time`` among them (e.g. :data:`METRIC_COLUMNS`; a block of the response holds
    the signals asked for), or False for summary-only flights (each response's outcome and
    counters, its time and signals empty). Writing the whole record is about 15 % of a flight's
    time; the flights themselves are the same either way.

    Returns, in order, for each run its :class:`Response` (``info['wall_s']``: the flight's own
    time) or the exception that refused it (an :class:`InputError`, or the ValueError of a
    configuration the core refuses), as :func:`simulate` would have raised it."""
    if columns is not True and columns is not False:
        try:
            names = () if isinstance(columns, (str, bytes)) else tuple(columns)
        except TypeError:
            names = ()
        if "time" not in names or not all(isinstance(n, str) for n in names):
            raise InputError(f"columns: must be True, False or a list of field names with time "
                             f"among them (got {columns!r})")
        columns = list(names)
    results, configs, laws = [], [], []
    for run in runs:
        scenario, law, seed = (*run, None)[:3]
        try:
            configs.append(_checked_config(scenario, law, seed))
            laws.append(law)
            results.append(None)
        except InputError as exc:
            results.append(exc)
    try:
        flown = iter(zip(laws, _core.simulate_many(configs, threads, columns)))
    except ValueError as exc:  # the core's word on threads or a column it does not record
        raise InputError(str(exc)) from None
    for i, result in enumerate(results):
        if result is None:
            law, run = next(flown)
            if run["exit"] == _core.ExitStatus.invalid_configuration:
                results[i] = ValueError(run["exit_status"])
            else:
                results[i] = _response(law, run)
                results[i].info["wall_s"] = run["wall_s"]
    return results


def simulate_all(scenario: Scenario, laws=None, seed: int | None = None) -> ResponseSet:
    """Fly each of ``laws`` (None: the scenario's controllers) with the same seed."""
    laws = scenario.controllers if laws is None else list(laws)
    if not laws:
        raise InputError("controllers: name at least one law to fly")
    return ResponseSet({law: simulate(scenario, law, seed) for law in laws})


# ---- metrics (the paper's measures) ---------------------------------------------------------

def euclidean_error(r: Response) -> np.ndarray:
    e = np.vstack([r.signal(f"{a}_ref") - r.state(a) for a in POSITION])
    return np.sqrt((e**2).sum(axis=0))


def abs_z_error(r: Response) -> np.ndarray:
    return np.abs(r.signal("z_ref") - r.state("z"))


def metrics(r: Response, start: float = 0.0) -> dict:
    """Mean Euclidean and mean |z| error (m) from time ``start`` on."""
    keep = r.time >= start
    euclidean = euclidean_error(r)[keep]
    return {
        "mean_euclidean_error_m": float(euclidean.mean()),
        "mean_abs_z_error_m": float(abs_z_error(r)[keep].mean()),
        "max_euclidean_error_m": float(euclidean.max()),
        "exit_status": r.exit_status,
    }
