"""Scenario files: a bare packaged name is found wherever the command runs, a missing file is
one line that lists the packaged ones."""

import pytest

from slflc.paper import case_studies
from slflc.scenario.files import load_scenario, packaged_scenario
from slflc.scenario.schema import ScenarioError


def test_a_packaged_scenario_loads_by_its_bare_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no such file here
    loaded = load_scenario("case_III_wind.toml")
    assert loaded == case_studies.load_case("case_III")
    assert packaged_scenario("case_III_wind.toml").is_file()
    assert packaged_scenario("sub/case_III_wind.toml") is None  # a path is a path
    assert packaged_scenario("nonesuch.toml") is None


def test_a_file_here_wins_over_the_packaged_one_of_its_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "case_III_wind.toml").write_text('name = "mine"\nduration = 5.0\n')
    assert load_scenario("case_III_wind.toml").name == "mine"


def test_a_missing_scenario_names_the_packaged_ones(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScenarioError) as caught:
        load_scenario("case_3.toml")
    message = str(caught.value)
    assert message.startswith("case_3.toml: cannot read (No such file or directory; the packaged "
                              "scenarios: ")
    assert "case_III_wind.toml" in message and "\n" not in message
