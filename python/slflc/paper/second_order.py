"""Section IV: the second-order example of eq. 33 flown by NCP, FLC, FLC-I and SL-FLC (Fig. 2),
and by baselines that are not in the paper (SL-FLC's equivalent PID, L1, INDI).

NCP ("nominal control performance") is traditional FLC with k = k_des on the undisturbed plant;
the others fly the plant with Delta(x) = x1^2 and w = 5. The PID is derived from SL-FLC's
parameters (pid_equivalent_of); L1 and INDI fly k = k_des with the core's default adaptation
(L1: C(s) at 2 /s, predictor pole 1 /s, Ts = the sample time; INDI: filter 20 /s, no actuator
lag, the acceleration from the velocity difference: the plant has no accelerometer).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, create_model, model_validator

from slflc import _core
from slflc.report import plots
from slflc.core.laws import make_params
from slflc.core.parameters import copy_declared, schema_fields
from slflc.sim.response import Response
from slflc.core.errors import InputError
from slflc.core.storage import replacing

#: the example's controllers: the paper's four (Fig. 2: NCP, FLC, FLC-I, SL-FLC) and three of
#: the baselines; the labels of the laws are the core's registry's
CONTROLLERS = ("ncp", "flc", "flc_i", "sl_flc", "pid_equivalent", "l1", "indi")
LABELS = {"ncp": "NCP", **{law: _core.laws[law]["label"] for law in CONTROLLERS[1:]}}


class _StudyBase(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    @model_validator(mode="after")
    def _sample_fits(self):
        if self.sample_time > self.duration:
            raise InputError("sample_time: must not exceed duration")
        return self

    def controller_params(self, name: str):
        """The core's parameters of one controller of the study.

        Parameters
        ----------
        name : str
            One of :data:`CONTROLLERS`; 'ncp' and 'flc' are both FLC with the desired gains.

        Returns
        -------
        FlcParams, FlcIParams, SlflcParams, PidEquivalentParams, L1Params or IndiParams

        Raises
        ------
        InputError
            For any other name.
        """
        if name in ("ncp", "flc"):
            return make_params("flc", k1=self.k1_des, k2=self.k2_des)
        if name == "flc_i":
            return make_params("flc_i", k1=self.k1_des, k2=self.k2_des, k_int=self.k_int)
        if name in ("sl_flc", "pid_equivalent"):
            params = _core.second_order_slflc_params(
                copy_declared(_core.SecondOrderStudy(), self, "SecondOrderStudy"))
            return _checked(params if name == "sl_flc" else _core.pid_equivalent_of(params))
        if name in ("l1", "indi"):
            return make_params(name, k1=self.k1_des, k2=self.k2_des)
        raise InputError(f"controller: must be one of {', '.join(CONTROLLERS)} (got {name!r})")


def _checked(params):
    """``params`` if the core accepts them, else an InputError naming the field."""
    try:
        _core.check_params(params)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    return params


#: The Section IV set-up; fields, ranges and defaults (the paper's) are the core's declaration
#: (SLFLC_SECTION_IV_PARAMETERS in cpp/sim/include/slflc/sim/second_order.hpp).
SecondOrderStudy = create_model("SecondOrderStudy", __base__=_StudyBase,
                                __doc__="""The Section IV set-up; defaults are the paper's.

    Fields (see docs/parameters.md): duration and sample_time Ts (s; Ts may not exceed the
    duration), substeps (RK4 steps per sample), x1_0 and x2_0, the desired (NCP's, FLC's) and
    SL-FLC's initial gains, d_hat(0), alpha_gains (alpha_1 = alpha_2), alpha_d, FLC-I's k_int,
    w and delta_gain (Delta(x) = delta_gain x1^2).

    Raises
    ------
    pydantic.ValidationError
        For a value out of its range, or a sample time longer than the duration.
    """,
                                **schema_fields("SecondOrderStudy"))


def simulate(study: SecondOrderStudy, name: str) -> Response:
    """Fly one controller of the study through the C++ closed loop.

    Parameters
    ----------
    study : SecondOrderStudy
    name : str
        One of :data:`CONTROLLERS`; 'ncp' flies the undisturbed plant.

    Returns
    -------
    Response
        States x1, x2; inputs u, v; gains k1, k2; d_hat; signals d and step_status.

    Raises
    ------
    InputError
        For a name not in :data:`CONTROLLERS`.
    """
    disturbed = name != "ncp"
    run = _core.simulate_second_order(
        study.controller_params(name),
        delta_gain=study.delta_gain if disturbed else 0.0,
        w=study.w if disturbed else 0.0,
        x1_0=study.x1_0,
        x2_0=study.x2_0,
        duration=study.duration,
        sample_time=study.sample_time,
        substeps=study.substeps,
    )
    return Response(
        label=name,
        time=run["time"],
        states=np.vstack([run["x1"], run["x2"]]),
        state_names=("x1", "x2"),
        inputs=np.vstack([run["u"], run["v"]]),
        input_names=("u", "v"),
        gains=np.vstack([run["k1"], run["k2"]]),
        gain_names=("k1", "k2"),
        disturbance_estimate=run["disturbance_estimate"][None, :],
        disturbance_names=("d_hat",),
        status=run["exit"].name,
        exit_status=run["exit_status"],
        signals={"d": run["disturbance"], "step_status": run["status"]},
    )


def run_study(study: SecondOrderStudy | None = None) -> dict[str, Response]:
    """Fly every controller of :data:`CONTROLLERS`.

    Parameters
    ----------
    study : SecondOrderStudy, optional
        Default: the paper's set-up.

    Returns
    -------
    dict of str to Response
    """
    study = study or SecondOrderStudy()
    return {name: simulate(study, name) for name in CONTROLLERS}


def summarize(responses: dict[str, Response]) -> dict:
    """The ``second_order`` object of summary.json.

    Parameters
    ----------
    responses : dict of str to Response
        The study's runs; 'ncp' and 'sl_flc' are required.

    Returns
    -------
    dict
        controller -> final x1 and x2, RMS of x1 minus NCP's x1, exit status; SL-FLC's entry
        also has its final k1, k2 and d_hat.
    """
    ncp_x1 = responses["ncp"].state("x1")
    summary = {}
    for name, r in responses.items():
        x1 = r.state("x1")
        entry = {
            "final_x1": float(x1[-1]),
            "final_x2": float(r.state("x2")[-1]),
            "rms_deviation_from_ncp": float(np.sqrt(np.mean((x1 - ncp_x1) ** 2))),
            "exit_status": r.exit_status,
        }
        if name == "sl_flc":
            entry["final_k1"] = float(r.gains[0, -1])
            entry["final_k2"] = float(r.gains[1, -1])
            entry["final_d_hat"] = float(r.disturbance_estimate[0, -1])
        summary[name] = entry
    return summary


def format_table(summary: dict) -> str:
    """The study's summary for the terminal.

    Parameters
    ----------
    summary : dict
        As returned by :func:`summarize`; 'sl_flc' is required.

    Returns
    -------
    str
        One line per controller (final x1 and x2, RMS against NCP), then SL-FLC's final gains
        and d_hat.
    """
    lines = [f"{'controller':<10} {'final x1':>10} {'final x2':>10} {'RMS vs NCP':>11}"]
    for name, s in summary.items():
        lines.append(
            f"{LABELS[name]:<10} {s['final_x1']:>10.4f} {s['final_x2']:>10.4f} "
            f"{s['rms_deviation_from_ncp']:>11.4f}"
        )
    sl = summary["sl_flc"]
    lines.append(
        f"SL-FLC final k1 = {sl['final_k1']:.3f}, k2 = {sl['final_k2']:.3f}, "
        f"d_hat = {sl['final_d_hat']:.4f} (true d -> 5)"
    )
    return "\n".join(lines)


def write_outputs(responses: dict[str, Response], out_dir: Path) -> dict:
    """Write the Fig. 2 panels and the time series.

    Parameters
    ----------
    responses : dict of str to Response
        The study's runs.
    out_dir : pathlib.Path
        Panels go to DIR/figures/second_order/, the series to DIR/data/second_order.parquet.

    Returns
    -------
    dict
        As :func:`summarize`.
    """
    out_dir = Path(out_dir)
    plots.second_order_panels(responses, out_dir / "figures" / "second_order", LABELS)
    data_dir = out_dir / "data"
    data_dir.mkdir(parents=True, exist_ok=True)
    import pandas as pd

    frame = pd.concat(
        [r.to_dataframe().assign(controller=name) for name, r in responses.items()],
        ignore_index=True,
    )
    with replacing(data_dir / "second_order.parquet") as tmp:
        frame.to_parquet(tmp, index=False)
    return summarize(responses)


def reproduce(out_dir: Path, study: SecondOrderStudy | None = None) -> dict:
    """Fly the study and write its outputs (see :func:`write_outputs`).

    Parameters
    ----------
    out_dir : pathlib.Path
    study : SecondOrderStudy, optional
        Default: the paper's set-up.

    Returns
    -------
    dict
        As :func:`summarize`.
    """
    responses = run_study(study)
    return write_outputs(responses, Path(out_dir))
