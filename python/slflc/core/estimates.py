"""The plausibility check of a position estimate, shared by the flight runtime and the RotorPy
adapter: finite, no faster than the scenario's ``[flight] max_speed``, and no jump beyond what
that speed covers in the time since the last accepted estimate (plus 0.5 m)."""

from __future__ import annotations

import math
from typing import Sequence

JUMP_SLACK_M = 0.5


def plausible(position: Sequence[float], velocity: Sequence[float], previous: Sequence[float] | None,
              gap: float, max_speed: float) -> bool:
    """Whether an estimate (position in m, velocity in m/s) may follow the last accepted
    position ``previous`` (None: none yet) after ``gap`` seconds."""
    values = tuple(position) + tuple(velocity)
    if not all(math.isfinite(v) for v in values):
        return False
    if math.sqrt(sum(v * v for v in velocity)) > max_speed:
        return False
    if previous is not None and math.dist(position, previous) > max_speed * gap + JUMP_SLACK_M:
        return False
    return True
