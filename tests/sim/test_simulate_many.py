"""Many flights in one call (simulate_many): the same responses as one simulate() each, on one
thread or two, and a refused flight is its error in its place, the others flown."""

import numpy as np
import pytest

from slflc import _core
from slflc.core.errors import InputError
from slflc.scenario.files import parse_scenario
from slflc.scenario.configuration import flight_config
from slflc.sim import flight


def _scenario(airframe="tricopter", **extra):
    return parse_scenario({"duration": 3.0, "vehicle": {"airframe": airframe}, **extra}, "batch")


RUNS = [(_scenario(), "sl_flc", 1), (_scenario("quad_x"), "flc", 2), (_scenario("hex_x"), "sl_flc", 3),
        (_scenario(), "sl_flc", 4)]


@pytest.mark.parametrize("threads", [1, 2])
def test_the_same_responses_as_one_flight_at_a_time(threads):
    batch = flight.simulate_many(RUNS, threads=threads)
    assert len(batch) == len(RUNS)
    for (scenario, law, seed), got in zip(RUNS, batch):
        want = flight.simulate(scenario, law, seed)
        assert got.exit_status == want.exit_status
        np.testing.assert_array_equal(got.time, want.time)
        np.testing.assert_array_equal(got.states, want.states)
        np.testing.assert_array_equal(got.gains, want.gains)
        assert got.info["wall_s"] > 0.0
    # different seeds fly differently (the comparison above could not pass by accident)
    assert not np.array_equal(batch[0].states, batch[3].states)


def test_a_refused_flight_is_its_error_in_its_place():
    runs = [RUNS[0], (_scenario(), "no_such_law"), RUNS[1], ("not a scenario", "flc")]
    batch = flight.simulate_many(runs, threads=2)
    assert isinstance(batch[1], InputError) and "no_such_law" in str(batch[1])
    assert isinstance(batch[3], InputError) and "scenario" in str(batch[3])
    assert batch[0].exit_status.startswith("completed")
    assert batch[2].exit_status.startswith("completed")


def test_the_core_refuses_a_bad_config_in_its_run_without_raising():
    good = flight_config(_scenario(), "flc")
    bad = flight_config(_scenario(), "flc")
    bad.physics_hz = -1.0
    runs = _core.simulate_many([good, bad], threads=2)
    assert runs[0]["exit"] == _core.ExitStatus.completed
    assert runs[1]["exit"] == _core.ExitStatus.invalid_configuration
    assert "physics_hz" in runs[1]["exit_status"]
    summary = _core.simulate_many([good], threads=1, columns=False)[0]
    assert summary["columns"] == {} and summary["physics_steps"] == runs[0]["physics_steps"]
    with pytest.raises(ValueError, match="threads"):
        _core.simulate_many([good], threads=-1)


def test_a_flight_records_only_the_columns_asked_for_with_the_same_values():
    """The campaign's and the seed study's flights record what their metrics read: the values
    are the whole record's, and the metrics the same to the bit."""
    scenario = _scenario()
    full, part = (flight.simulate_many([(scenario, "sl_flc", 2)], threads=1, columns=c)[0]
                  for c in (True, flight.METRIC_COLUMNS))
    assert part.state_names == ("x", "y", "z") and part.gain_names == ()
    assert set(part.signals) == set()
    assert flight.metrics(part) == flight.metrics(full)
    for name in flight.METRIC_COLUMNS[1:]:
        np.testing.assert_array_equal(part.signal(name), full.signal(name))


def test_a_summary_only_flight_keeps_its_outcome_and_counters():
    scenario = _scenario()
    full, summary = (flight.simulate_many([(scenario, "sl_flc", 2)], threads=1, columns=c)[0]
                     for c in (True, False))
    assert summary.time.size == 0 and summary.states.shape == (0, 0)
    assert summary.exit_status == full.exit_status and summary.status == full.status
    assert summary.info["mixer_saturations"] == full.info["mixer_saturations"]
    names = np.array(flight.METRIC_COLUMNS)  # any sequence of names, a NumPy array too
    assert flight.metrics(flight.simulate_many([(scenario, "sl_flc", 2)], 1, names)[0]) == flight.metrics(full)


@pytest.mark.parametrize("columns", [["x", "y"], [], "time", [1, 2], None, 3])
def test_columns_that_are_not_a_list_of_fields_with_time_are_refused(columns):
    with pytest.raises(InputError, match="columns"):
        flight.simulate_many([(_scenario(), "flc")], threads=1, columns=columns)


@pytest.mark.parametrize("bad, says", [("loop_jitter", "only by the flight runtime"),
                                       ("no_such_field", "not a field of the flight record")])
def test_the_core_names_a_column_it_does_not_record(bad, says):
    good = flight_config(_scenario(), "flc")
    with pytest.raises(ValueError, match=f"columns: {bad} .*{says}"):
        _core.simulate_many([good], threads=1, columns=["time", bad])
    with pytest.raises(ValueError, match=f"columns: {bad}"):
        flight.simulate_many([(_scenario(), "flc")], threads=1, columns=["time", bad])
