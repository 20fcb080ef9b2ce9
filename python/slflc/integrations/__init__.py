"""slflc inside other simulators (RotorPy)."""

from slflc.integrations.rotorpy import SlflcControl, fly_circle

__all__ = [
    "SlflcControl", "fly_circle",
]
