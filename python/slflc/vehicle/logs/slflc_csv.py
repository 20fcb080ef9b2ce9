"""The CSV log of ``slflc fly`` (:func:`slflc.vehicle.flight_log.read_log`, or the same lines in
its ROS 2 bag) as a :class:`~.table.FlightTable`: already in the core's frames, at the runtime's
cycle. A cycle that did not step the core (a held one, or one without an estimate before the
first or at the hand-back) is no sample; a field beyond :data:`DAMAGED` (no vehicle's) is a damaged write, read as missing (the
segmentation ends a segment there). slflc's world frame has the ground at z = 0, so the height
is z: a flight may start airborne (``slflc sitl`` places the vehicle at the trajectory's start)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from slflc.vehicle.logs import table
from slflc.vehicle import flight_log

DAMAGED = 1e6  # |value| beyond it in a position, velocity, angle or thrust: not a measurement


def read(path) -> table.FlightTable:
    frame = flight_log.read_log(path)
    keep = flight_log.stepped_rows(frame) & np.isfinite(pd.to_numeric(frame["time"], errors="coerce"))
    frame = frame[keep]
    t = flight_log.increasing_time(frame["time"].to_numpy(float), str(path), rows=np.flatnonzero(keep))
    frame = frame.reset_index(drop=True)
    columns = {name: frame[name].to_numpy(float) for name in table.SIGNALS if name in frame and name != "thrust"}
    columns["thrust"] = frame["thrust_normalised"].to_numpy(float)
    columns = {name: np.where(np.abs(v) > DAMAGED, np.nan, v) for name, v in columns.items()}
    columns["height"] = columns["z"]
    columns["mode"] = frame["mode"].astype(str).to_numpy()
    phase = frame["phase"].astype(str).to_numpy()
    columns["armed"] = np.isin(phase, ("offboard", "hold", "land", "takeoff", "armed")).astype(float) \
        if np.isin(phase, ("offboard",)).any() else np.ones(len(t))
    airframe = {"kind": "multirotor", "evidence": "an slflc fly log (its scenario's vehicle)"}
    tab = table.assemble(path, "slflc CSV", "the autopilot's estimate as slflc fly received it",
                         t, columns, {"cycle": table.rate_hz(t)}, {}, airframe)
    tab.frame["phase"] = phase
    return tab
