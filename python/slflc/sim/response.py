"""Result objects of simulations and flights, in the manner of python-control's time responses:
checked shapes, named signals with units, ``to_pandas`` and ``plot``; and a set of responses of
several laws flown through the same scenario.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Iterator, Mapping, Sequence

import numpy as np
from slflc.core.storage import replacing

if TYPE_CHECKING:
    import pandas

#: The values of :attr:`Response.status`: the core's ExitStatus names, and ``failed`` for a real
#: flight that ended in a failsafe or was refused.
STATUSES = ("completed", "crashed", "diverged", "invalid_configuration", "failed")


@dataclass
class Response:
    """One closed-loop run.

    Parameters
    ----------
    label : str
        What flew (a law's name, say).
    time : array_like, shape (n,)
        Sample times (s).
    states, inputs, gains, disturbance_estimate : array_like, shape (k, n)
        Blocks of named signals: one row per name in the matching ``*_names``, one column per
        sample. A 1-D array is taken as a single row.
    state_names, input_names, gain_names, disturbance_names : sequence of str
        The names of each block's rows.
    reference : array_like, shape (k, n), optional
        The reference the controller followed, one row per ``reference_names`` entry.
    signals : mapping of str to array_like, shape (n,)
        Every other recorded signal by name.
    status : str
        How the run ended, one of :data:`STATUSES`.
    exit_status : str
        The same in words, with its detail (``"crashed: hit the ground at t = 3.2 s"``).
    info : dict
        Counters and facts of the run (rejected estimates, sensor faults, ...).
    units : mapping of str to str
        Each signal's unit, where known.

    Raises
    ------
    ValueError
        When a block's shape does not match its names and the number of samples, or ``status``
        is not one of :data:`STATUSES`.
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
    reference: np.ndarray | None = None
    reference_names: Sequence[str] = ()
    signals: Mapping[str, np.ndarray] = field(default_factory=dict)
    status: str = "completed"
    exit_status: str = "completed"
    info: dict = field(default_factory=dict)
    units: Mapping[str, str] = field(default_factory=dict)

    _BLOCKS = (("states", "state_names"), ("inputs", "input_names"), ("gains", "gain_names"),
               ("disturbance_estimate", "disturbance_names"), ("reference", "reference_names"))

    def __post_init__(self) -> None:
        self.time = np.asarray(self.time, dtype=float)
        if self.time.ndim != 1:
            raise ValueError(f"time: must be 1-D (got shape {self.time.shape})")
        n = self.time.size
        if self.reference is None:
            self.reference = np.empty((0, n))
        seen: set[str] = {"time"}
        for block, names in self._BLOCKS:
            values = np.atleast_2d(np.asarray(getattr(self, block), dtype=float))
            labels = tuple(getattr(self, names))
            for label in labels:
                if label in seen:
                    raise ValueError(f"{names}: {label!r} names two signals (or 'time')")
                seen.add(label)
            if values.shape != (len(labels), n):
                raise ValueError(f"{block}: must have shape ({len(labels)}, {n}) for "
                                 f"{len(labels)} names and {n} samples (got {values.shape})")
            setattr(self, block, values)
            setattr(self, names, labels)
        signals = {}
        for name, values in self.signals.items():
            if name in seen:
                raise ValueError(f"signals[{name!r}]: names a signal of a block (or 'time')")
            values = np.asarray(values)
            if values.shape != (n,):
                raise ValueError(f"signals[{name!r}]: must have shape ({n},) (got {values.shape})")
            signals[name] = values
        self.signals = signals
        if self.status not in STATUSES:
            raise ValueError(f"status: must be one of {', '.join(STATUSES)} (got {self.status!r})")

    @property
    def completed(self) -> bool:
        """Whether the run reached its end."""
        return self.status == "completed"

    @property
    def signal_names(self) -> tuple[str, ...]:
        """Every named signal: the blocks' rows, then the other signals."""
        names: list[str] = []
        for block, labels in self._BLOCKS:
            names += getattr(self, labels)
        return tuple(names) + tuple(self.signals)

    def signal(self, name: str) -> np.ndarray:
        """The samples of the signal ``name`` (any block's row or other signal).

        Raises
        ------
        KeyError
            Naming the signals that exist.
        """
        for block, labels in self._BLOCKS:
            names = getattr(self, labels)
            if name in names:
                return getattr(self, block)[names.index(name)]
        if name in self.signals:
            return self.signals[name]
        raise KeyError(f"{name!r}: no such signal; signals: {', '.join(self.signal_names)}")

    def state(self, name: str) -> np.ndarray:
        """The samples of the state ``name`` (e.g. ``"x"`` or ``"x1"``)."""
        if name not in self.state_names:
            raise KeyError(f"{name!r}: no such state; states: {', '.join(self.state_names)}")
        return self.states[self.state_names.index(name)]

    def label_of(self, name: str) -> str:
        """``name`` with its unit, for an axis label."""
        unit = self.units.get(name, "")
        return f"{name} ({unit})" if unit else name

    def to_pandas(self) -> "pandas.DataFrame":
        """A table with one row per sample and one column per signal (``time`` first)."""
        columns: dict[str, np.ndarray] = {"time": self.time}
        for name in self.signal_names:
            columns[name] = self.signal(name)
        import pandas as pd  # here: pandas costs a third of a second to import

        frame = pd.DataFrame(columns)
        frame.attrs.update(label=self.label, status=self.status, exit_status=self.exit_status)
        return frame

    to_dataframe = to_pandas

    def to_parquet(self, path: str | Path) -> Path:
        """Write :meth:`to_pandas` with a ``controller`` column to ``path``."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        frame = self.to_pandas()
        frame.insert(0, "controller", self.label)
        with replacing(path) as tmp:
            frame.to_parquet(tmp, index=False)
        return path

    def plot(self, signals: Sequence[str] | None = None, ax=None):
        """Plot ``signals`` (default: the states) over time; returns the matplotlib axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(7, 3.5))
        for name in signals or self.state_names:
            ax.plot(self.time, self.signal(name), label=self.label_of(name))
        ax.set_xlabel("time (s)")
        ax.set_title(self.label)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best")
        return ax


class ResponseSet(Mapping[str, Response]):
    """Responses of several laws through one scenario, by law name, in the order flown.

    Parameters
    ----------
    responses : mapping of str to Response
        Each law's response.
    """

    def __init__(self, responses: Mapping[str, Response]):
        self._responses = dict(responses)
        for law, r in self._responses.items():
            if not isinstance(r, Response):
                raise TypeError(f"responses[{law!r}]: must be a Response (got {type(r).__name__})")

    def __getitem__(self, law: str) -> Response:
        return self._responses[law]

    def __iter__(self) -> Iterator[str]:
        return iter(self._responses)

    def __len__(self) -> int:
        return len(self._responses)

    def __repr__(self) -> str:
        return f"ResponseSet({', '.join(self._responses)})"

    def to_pandas(self) -> "pandas.DataFrame":
        """Every response's table stacked, with a ``controller`` column (empty for no response)."""
        import pandas as pd

        if not self._responses:
            return pd.DataFrame({"time": [], "controller": []})
        return pd.concat([r.to_pandas().assign(controller=law) for law, r in self.items()],
                         ignore_index=True)

    def plot(self, signal: str = "z", ax=None):
        """One signal of every response over time, in one axes; returns the axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(7, 3.5))
        for law, r in self.items():
            ax.plot(r.time, r.signal(signal), label=law)
        first = next(iter(self.values()), None)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(first.label_of(signal) if first else signal)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best")
        return ax
