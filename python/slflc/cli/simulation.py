"""``slflc simulate`` and ``slflc analyze``: flights of the simulated vehicle and the stability
analysis that guards them."""

from __future__ import annotations

import json

import click

from slflc.cli.errors import exit_for_flights, fail_on_value_error
from slflc.cli.options import (FiniteFloat, airframe_option, deprecated_time, duration_option,
                               out_option, scenario_argument, scenario_from, seed_option)
from slflc.scenario.overrides import with_overrides
from slflc.scenario.schema import LAWS


@click.command()
@scenario_argument
@click.option("--controller", "laws", multiple=True, type=click.Choice(LAWS),
              help="Laws to fly (repeatable). Default: the scenario's controllers.")
@click.option("--trajectory", type=click.Choice(["hover", "figure_eight", "circle_ground", "vertical_sine"]),
              help="Override the scenario's trajectory kind.")
@airframe_option
@duration_option("Flight time in s (default: the scenario's).")
@click.option("--time", "old_duration", type=FiniteFloat(min=0.01, max=36000), hidden=True,
              callback=deprecated_time, help="Deprecated name of --duration.")
@seed_option
@out_option("flight", "Folder for the flight data, figures and summary.")
@fail_on_value_error
def simulate(scenario_file, laws, trajectory, airframe, duration, old_duration, seed, out_dir) -> None:
    """Fly the simulated vehicle (default: the tricopter) through a scenario (TOML) or the
    default 8-shape.

    Flies each law of the scenario's controllers (or of --controller), with the same seed.
    Writes DIR/flight.parquet (every signal of every law), DIR/figures/*.png (the paper's panel
    set) and DIR/summary.json (mean Euclidean and |z| errors). Exits 1 if a flight crashed or
    diverged.
    """
    from slflc.report import runs

    scenario = with_overrides(scenario_from(scenario_file, laws), str(scenario_file or "scenario"),
                              trajectory=trajectory, airframe=airframe, seed=seed,
                              duration=duration if duration is not None else old_duration)
    summary = runs.simulate_to(scenario, out_dir, laws or None)
    click.echo(f"{scenario.name}: {scenario.vehicle.airframe}, {scenario.trajectory.kind}, "
               f"{scenario.duration:g} s")
    click.echo(runs.format_table(summary["controllers"]))
    click.echo(f"wrote {out_dir}/flight.parquet, {out_dir}/figures/, {out_dir}/summary.json")
    exit_for_flights({law: m["exit_status"] for law, m in summary["controllers"].items()
                      if law != "improvement_pct"})


@click.command(short_help="SL-FLC's stability per axis, predicted and flown.")
@scenario_argument
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--flights/--no-flights", default=True, show_default=True,
              help="Also fly the scenario to find where it loses the trajectory as alpha_d grows "
                   "(the flown onset, beside the predicted boundary).")
@fail_on_value_error
def analyze(scenario_file, as_json: bool, flights: bool) -> None:
    """SL-FLC's stability per axis: eq. 30, the equivalent PID, the sampled loop's poles with the
    vehicle's response identified on the simulated vehicle, the alpha_d at which that loop loses
    stability, and (with --flights) the alpha_d from which the flown scenario loses the
    trajectory, per axis and on every axis at once; then the pre-flight refusal's verdict (on a
    vehicle noisier than the idealised one, the calibrated one say, it also flies the scenario
    on ten noise seeds, as given and with its learning rates raised 1.2 times: the linear loop
    cannot see the noise's effect).

    The scenario is analysed even when it would not fly (which `simulate` refuses).
    """
    import warnings

    from slflc.core.errors import InputError
    from slflc.experiments import onset
    from slflc.scenario import stability
    from slflc.scenario.schema import Scenario
    from slflc.scenario.files import load_scenario

    scenario = (load_scenario(scenario_file, sampled_check=False, law_checks=False)
                if scenario_file else Scenario())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control's notes on its numerical method
        result = stability.analyze(scenario)
    predicted = [a.predicted_alpha_d for a in result.values() if a.predicted_alpha_d is not None]
    every_axis = {"predicted_alpha_d": min(predicted) if predicted else None}
    flown, not_flown = None, None
    if flights:
        try:
            flown = {axis: onset.flown_onset(scenario, i, start=a.predicted_alpha_d)
                     for i, (axis, a) in enumerate(result.items())}
            every_axis["flown_onset_alpha_d"] = onset.flown_onset(
                scenario, None, start=every_axis["predicted_alpha_d"])
        except InputError as exc:  # what the core refuses to fly even with allow_unstable
            flown, not_flown = None, str(exc)
            every_axis["flown_onset_alpha_d"] = None
            every_axis["not_flown"] = not_flown
    # what simulate and fly would say: the sampled loop, and on a noisy vehicle its flights
    refusal = stability.sampled_refusal(scenario)
    if as_json:
        out = {axis: {**a.as_dict(), **({"flown_onset_alpha_d": flown[axis]} if flown else {})}
               for axis, a in result.items()}
        click.echo(json.dumps({**out, "every_axis": every_axis, "refusal": refusal}))
    else:
        click.echo(stability.format_analysis(result, flown))
        line = f"alpha_d on every axis: predicted boundary {_alpha(every_axis['predicted_alpha_d'])}"
        if not_flown:
            line += f"; not flown: {not_flown}"
        elif flights:
            line += f", flown onset {_alpha(every_axis['flown_onset_alpha_d'])}"
        click.echo(line)
        click.echo(f"refusal: {refusal if refusal else 'none, SL-FLC may fly it'}")


def _alpha(value) -> str:
    return "none below 50" if value is None else f"{value:.3f}"
