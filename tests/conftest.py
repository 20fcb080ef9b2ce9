"""Fixtures shared by the tests, and the markers' rules.

Markers (registered in pyproject.toml): ``realtime`` for a test that runs a loop against the wall
clock (every test that starts `slflc sitl` / `slflc fly` processes through the ``processes``
fixture is one, and is marked here; so are the MAVSDK flights), ``slow`` for a test over about
5 s. The inner loop is ``python -m pytest -m "not slow and not realtime"``.
"""

import signal
import sys
from pathlib import Path

import pytest

# the helpers of the loopback flights (tests/loopback.py) import from any test folder
sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.fixture
def processes():
    """A list to append started processes to; each is killed (and reaped) after the test."""
    started = []
    yield started
    for p in started:
        if p.poll() is None:
            p.send_signal(signal.SIGCONT)
            p.kill()
        p.wait(timeout=5)
        p.stdout.close()


def pytest_collection_modifyitems(items):
    for item in items:
        if "processes" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.realtime)
