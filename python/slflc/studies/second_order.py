"""Section IV: the second-order example of eq. 33 flown by NCP, FLC, FLC-I and SL-FLC (Fig. 2).

NCP ("nominal control performance") is traditional FLC with k = k_des on the undisturbed plant;
FLC, FLC-I and SL-FLC fly the plant with Delta(x) = x1^2 and w = 5.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from slflc import _core, plots
from slflc.controllers import make_params
from slflc.response import Response
from slflc.errors import InputError

CONTROLLERS = ("ncp", "flc", "flc_i", "sl_flc")
LABELS = {"ncp": "NCP", "flc": "FLC", "flc_i": "FLC-I", "sl_flc": "SL-FLC"}


class SecondOrderStudy(BaseModel):
    """The Section IV set-up; defaults are the paper's.

    Parameters
    ----------
    duration, sample_time : float
        Simulated time and the controller's sample time Ts (s); Ts may not exceed the duration.
    substeps : int
        RK4 steps per sample.
    x1_0, x2_0 : float
        The initial state.
    k1_des, k2_des, k1_initial, k2_initial : float
        The desired (FLC's, NCP's) and SL-FLC's initial gains.
    disturbance_estimate_initial, alpha_gains, alpha_d : float
        SL-FLC's initial d_hat and learning rates (alpha_1 = alpha_2 = ``alpha_gains``).
    k_int : float
        FLC-I's integral gain (not given by the paper).
    w, delta_gain : float
        The external disturbance w and the modelling error Delta(x) = delta_gain x1^2.

    Raises
    ------
    pydantic.ValidationError
        For a value out of its range, or a sample time longer than the duration.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    duration: float = Field(5.0, gt=0, le=3600, description="simulated time (s)")
    sample_time: float = Field(0.01, gt=0, le=1, description="controller sample time Ts (s)")
    substeps: int = Field(10, ge=1, le=10000, description="RK4 steps per sample")
    x1_0: float = Field(5.0, ge=-100, le=100)
    x2_0: float = Field(0.0, ge=-100, le=100)
    k1_des: float = Field(25.0, gt=0)
    k2_des: float = Field(10.0, gt=0)
    k1_initial: float = Field(9.0, gt=0)
    k2_initial: float = Field(3.0, gt=0)
    disturbance_estimate_initial: float = 0.0
    alpha_gains: float = Field(0.75, ge=0, description="alpha_1 = alpha_2")
    alpha_d: float = Field(3.0, ge=0)
    # FLC-I's integral gain is not given by the paper. k_int = k1_des = 25 keeps the error
    # dynamics s^3 + 10 s^2 + 25 s + 25 well inside their Routh bound (k_int < k1 k2 = 250):
    # the nominal double pole at -5 moves to -6.9 and the integrator adds a slow, lightly damped
    # pair at -1.55 +- 1.1j -- the overshoot and long settling the paper describes (Remark 3).
    k_int: float = Field(25.0, gt=0)
    w: float = Field(5.0, description="external disturbance w")
    delta_gain: float = Field(1.0, description="modelling error Delta(x) = delta_gain * x1^2")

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
        FlcParams, FlcIParams or SlflcParams

        Raises
        ------
        InputError
            For any other name.
        """
        if name in ("ncp", "flc"):
            return make_params("flc", k1=self.k1_des, k2=self.k2_des)
        if name == "flc_i":
            return make_params("flc_i", k1=self.k1_des, k2=self.k2_des, k_int=self.k_int)
        if name == "sl_flc":
            return make_params(
                "sl_flc",
                k1_des=self.k1_des,
                k2_des=self.k2_des,
                k1_initial=self.k1_initial,
                k2_initial=self.k2_initial,
                disturbance_estimate_initial=self.disturbance_estimate_initial,
                alpha1=self.alpha_gains,
                alpha2=self.alpha_gains,
                alpha_d=self.alpha_d,
            )
        raise InputError(f"controller: must be one of {', '.join(CONTROLLERS)} (got {name!r})")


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
    plots.second_order_panels(responses, out_dir / "figures" / "second_order")
    data_dir = out_dir / "data"
    data_dir.mkdir(parents=True, exist_ok=True)
    import pandas as pd

    pd.concat(
        [r.to_dataframe().assign(controller=name) for name, r in responses.items()],
        ignore_index=True,
    ).to_parquet(data_dir / "second_order.parquet", index=False)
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
