"""slflc inside other simulators (RotorPy)."""
