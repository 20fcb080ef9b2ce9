"""The public API: what ``__all__`` names in slflc and in each layer exists, and no public name
hides a module of its package (``from slflc.paper import reproduce`` must stay the module)."""

import importlib
import pkgutil

import pytest

import slflc

PACKAGES = ["slflc"] + [f"slflc.{m.name}" for m in pkgutil.iter_modules(slflc.__path__) if m.ispkg]


@pytest.mark.parametrize("name", PACKAGES)
def test_every_public_name_exists(name):
    package = importlib.import_module(name)
    assert package.__all__, name
    assert [n for n in package.__all__ if not hasattr(package, n)] == []
    assert len(set(package.__all__)) == len(package.__all__)


@pytest.mark.parametrize("name", PACKAGES)
def test_no_public_name_shadows_a_module_of_its_package(name):
    package = importlib.import_module(name)
    modules = {m.name for m in pkgutil.iter_modules(package.__path__)}
    assert modules.isdisjoint(package.__all__)


def test_the_everyday_api_flies_a_scenario():
    response = slflc.simulate(slflc.Scenario(duration=1.0), "sl_flc")
    assert isinstance(response, slflc.Response)
    assert response.exit_status.startswith("completed")
    assert response.time[-1] == pytest.approx(1.0, abs=0.02)
    assert isinstance(slflc.make_axis("sl_flc"), slflc.SlflcAxis)
