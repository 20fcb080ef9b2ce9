"""Bad input never crashes and never yields a NaN command."""

import math

import pytest
from click.testing import CliRunner

import slflc
from slflc.cli import main
from slflc.paper.second_order import SecondOrderStudy


def sl_params(**changes):
    values = dict(k1_des=25, k2_des=10, k1_initial=9, k2_initial=3, alpha1=0.75, alpha2=0.75,
                  alpha_d=3)
    values.update(changes)
    return values


@pytest.mark.parametrize(
    "field, value",
    [("alpha1", -0.1), ("alpha_d", -3.0), ("k1_initial", -9.0), ("k2_des", math.nan),
     ("dead_zone_e1", -1.0), ("acceleration_filter_tau", -0.1)],
)
def test_invalid_parameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=rf"^{field}: must"):
        slflc.make_params("sl_flc", sl_params(**{field: value}))


def test_unknown_field_is_named():
    with pytest.raises(ValueError, match=r"^k3: unknown field for sl_flc"):
        slflc.make_params("sl_flc", sl_params(k3=1.0))


def test_unstable_parameters_are_refused_unless_overridden():
    values = sl_params(k1_initial=0.1, k2_initial=0.1, k1_des=100, k2_des=0.1, alpha_d=1)
    with pytest.raises(ValueError, match=r"eq\. 30"):
        slflc.make_axis("sl_flc", values)
    axis = slflc.make_axis("sl_flc", values, allow_unstable=True)
    assert axis.k1 == pytest.approx(0.1)


@pytest.mark.parametrize("law", ["flc", "flc_i", "sl_flc", "dob_flc"])
def test_nan_inf_measurements_and_bad_dt_are_flagged_never_nan(law):
    values = {"flc": dict(k1=25, k2=10), "flc_i": dict(k1=25, k2=10, k_int=25),
              "sl_flc": sl_params(), "dob_flc": dict(k1=25, k2=10, observer_gain=5)}[law]
    axis = slflc.make_axis(law, values)
    good = axis.step(0.3, 0.1)
    bad_calls = [
        dict(position=math.nan, velocity=0.0),
        dict(position=0.0, velocity=math.inf),
        dict(position=0.0, velocity=0.0, acceleration=-math.inf),
        dict(position=0.0, velocity=0.0, reference_position=math.nan),
        dict(position=0.0, velocity=0.0, dt=0.0),
        dict(position=0.0, velocity=0.0, dt=-0.01),
    ]
    for call in bad_calls:
        out = axis.step(**call)
        assert out.rejected
        assert out.command == good.command
        assert math.isfinite(out.command)
    assert axis.counters["rejected"] == len(bad_calls)
    assert math.isfinite(axis.step(0.2, 0.0).command)


def test_commands_stay_inside_their_limits():
    axis = slflc.make_axis("sl_flc", sl_params(), command_min=-3, command_max=3)
    for i in range(500):
        out = axis.step(10 * math.sin(0.05 * i), 30 * math.cos(0.11 * i))
        assert -3 <= out.command <= 3


def test_study_configuration_errors_name_the_field():
    with pytest.raises(ValueError, match="sample_time"):
        SecondOrderStudy(sample_time=-0.01)
    with pytest.raises(ValueError, match="substeps"):
        slflc.simulate_second_order(slflc.FlcParams(), 0, 0, 1, 0, 1.0, 0.01, 0)


def test_cli_unknown_option_exits_2():
    result = CliRunner().invoke(main, ["reproduce", "--only", "nonsense"])
    assert result.exit_code == 2


def test_a_law_not_flown_is_not_checked(tmp_path):
    """SL-FLC's stability refusal guards SL-FLC: a file whose alpha_d SL-FLC could not fly still
    flies FLC chosen with --controller (FLC has no alpha_d), and is refused for SL-FLC."""
    path = tmp_path / "near.toml"
    path.write_text('controllers = ["sl_flc", "flc"]\nduration = 2.0\n'
                    "[controller]\ndisturbance_learning_rates = [2.1, 2.1, 2.1]\n")
    flc = CliRunner().invoke(main, ["simulate", str(path), "--controller", "flc", "--out", str(tmp_path / "a")])
    assert flc.exit_code == 0, flc.output
    both = CliRunner().invoke(main, ["simulate", str(path), "--out", str(tmp_path / "b")])
    assert both.exit_code == 2 and "disturbance_learning_rates (x, sl_flc)" in both.output
    sl = CliRunner().invoke(main, ["simulate", str(path), "--controller", "sl_flc", "--out", str(tmp_path / "c")])
    assert sl.exit_code == 2
