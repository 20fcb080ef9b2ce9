"""The CSV log of ``slflc fly`` (:func:`slflc.vehicle.flight_log.read_log`) as a
:class:`~.table.FlightTable`: already in the core's frames, at the runtime's cycle."""

from __future__ import annotations

import numpy as np

from slflc.vehicle.logs import table
from slflc.vehicle import flight_log


def read(path) -> table.FlightTable:

    frame = flight_log.read_log(path)
    t = table.check_time(path, "the log's", frame["time"].to_numpy(float))
    columns = {name: frame[name].to_numpy(float) for name in table.SIGNALS if name in frame and name != "thrust"}
    columns["thrust"] = frame["thrust_normalised"].to_numpy(float)
    columns["mode"] = frame["mode"].astype(str).to_numpy()
    phase = frame["phase"].astype(str).to_numpy()
    columns["armed"] = np.isin(phase, ("offboard", "hold", "land", "takeoff", "armed")).astype(float) \
        if np.isin(phase, ("offboard",)).any() else np.ones(len(t))
    airframe = {"kind": "multirotor", "evidence": "an slflc fly log (its scenario's vehicle)"}
    tab = table.assemble(path, "slflc CSV", "the autopilot's estimate as slflc fly received it",
                         t, columns, {"cycle": table.rate_hz(t)}, {}, airframe)
    tab.frame["phase"] = phase
    return tab
