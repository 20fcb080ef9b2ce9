"""The statistics campaigns shipped in the package (Figs. 8, 9 and 12) are the paper's
statistics runs: every point resolves to the scenario that case_studies.mass_drop_runs and
wind_runs build, with the same level and run."""

import pytest

from slflc.experiments import campaign_spec
from slflc.scenario.files import parse_scenario
from slflc.paper import case_studies


@pytest.mark.parametrize("name, jobs", [("stats_mass_drop.toml", case_studies.mass_drop_runs),
                                        ("stats_wind.toml", case_studies.wind_runs)])
def test_statistics_campaign_flies_the_statistics_runs(name, jobs):
    spec = campaign_spec.packaged_campaign(name)
    spec.controllers = ["flc"]
    flights = campaign_spec.expand(spec)
    expected = jobs()
    assert len(flights) == len(expected)
    for f, job in zip(flights, expected):
        want = parse_scenario(job.scenario, job.scenario["name"]).model_dump(mode="json")
        got = dict(f.scenario, name=want["name"])  # the name is the only difference
        assert got == want
        assert (f.tags["level"], f.tags["run"]) == (job.level, job.run)
