"""Result objects of simulations and flights, in the style of python-control's responses."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import pandas as pd


@dataclass
class Response:
    """One closed-loop run.

    ``states``, ``inputs`` and ``gains`` are 2-D arrays with one row per named signal and one
    column per sample at ``time``; ``disturbance_estimate`` holds one row per controlled axis.
    ``exit_status`` says in words why the run ended.
    """

    label: str
    time: np.ndarray
    states: np.ndarray
    state_names: Sequence[str]
    inputs: np.ndarray
    input_names: Sequence[str]
    gains: np.ndarray
    gain_names: Sequence[str]
    disturbance_estimate: np.ndarray
    disturbance_names: Sequence[str]
    exit_status: str = "completed"
    extra: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.states = np.atleast_2d(self.states)
        self.inputs = np.atleast_2d(self.inputs)
        self.gains = np.atleast_2d(self.gains)
        self.disturbance_estimate = np.atleast_2d(self.disturbance_estimate)

    @property
    def completed(self) -> bool:
        return self.exit_status.startswith("completed")

    def state(self, name: str) -> np.ndarray:
        return self.states[list(self.state_names).index(name)]

    def to_dataframe(self) -> pd.DataFrame:
        """A table with one row per sample and one column per signal."""
        columns: dict[str, np.ndarray] = {"time": self.time}
        for block, names in (
            (self.states, self.state_names),
            (self.inputs, self.input_names),
            (self.gains, self.gain_names),
            (self.disturbance_estimate, self.disturbance_names),
        ):
            for row, name in zip(block, names):
                columns[name] = row
        columns.update(self.extra)
        frame = pd.DataFrame(columns)
        frame.attrs["label"] = self.label
        frame.attrs["exit_status"] = self.exit_status
        return frame

    def to_parquet(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        frame = self.to_dataframe()
        frame.insert(0, "controller", self.label)
        frame.to_parquet(path, index=False)
        return path

    def plot(self, ax=None):
        """Plot every state over time; returns the matplotlib axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(7, 3.5))
        for row, name in zip(self.states, self.state_names):
            ax.plot(self.time, row, label=name)
        ax.set_xlabel("time (s)")
        ax.set_title(self.label)
        ax.grid(True, alpha=0.3)
        ax.legend()
        return ax
