"""simulate() refuses what is not a scenario in one line (no AttributeError)."""

import pytest

from slflc.core.errors import InputError
from slflc.sim import flight


@pytest.mark.parametrize("scenario", [None, {"duration": 1.0}, "case_I_mass.toml"])
def test_simulate_needs_a_scenario(scenario):
    with pytest.raises(InputError, match=r"^scenario: must be a Scenario \(load_scenario\(\) gives one; got "):
        flight.simulate(scenario, "flc")
