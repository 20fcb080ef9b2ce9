"""``slflc replay``: a log's commands fed through the simulated vehicle in windows.

Each window (:data:`WINDOW_S`) of every airborne segment starts the core's ``SimulatedVehicle``
at the logged position (height above the segment's ground), velocity and attitude
(``place_at``, which clears a crash or divergence of the window before and measures the 50 m
guard from the window's start), then feeds it the logged roll, pitch and yaw commands and the
collective (as force: ``u m g / hover_thrust``, the scenario's [flight] hover_thrust) sample by
sample. A window that crashes or diverges is reported and left out of the errors.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from slflc import _core
from slflc.scenario import configuration
from slflc.vehicle.logs import segments as seg
from slflc.vehicle.logs.table import FlightTable
from slflc.core.storage import save_figure, write_text

WINDOW_S = 4.0
SIGNALS = ("roll", "pitch", "vx", "vy", "vz")


def replay(tab: FlightTable, scenario, law: str = "flc") -> dict:
    """The replay of ``tab`` through the vehicle of ``scenario`` (see the module's notes)."""

    cfg = configuration.flight_config(scenario, law)
    weight = cfg.vehicle.mass * _core.standard_gravity / float(scenario.flight.hover_thrust)
    vehicle = _core.SimulatedVehicle(cfg)
    f = tab.frame
    col = {n: f[n].to_numpy(float) for n in ("time", "x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw",
                                             "roll_cmd", "pitch_cmd", "yaw_cmd", "thrust")}
    t = col["time"]
    logged = {n: [] for n in SIGNALS}
    simulated = {n: [] for n in SIGNALS}
    times, windows, failed = [], 0, []
    for s in seg.usable_flight(tab):
        start = s.start
        while start < s.stop - 2:
            end = min(s.stop, int(np.searchsorted(t, t[start] + WINDOW_S)))
            vehicle.place_at((col["x"][start], col["y"][start], col["z"][start] - s.ground),
                             (col["vx"][start], col["vy"][start], col["vz"][start]),
                             col["roll"][start], col["pitch"][start], col["yaw"][start])
            windows += 1
            rows = []
            for k in range(start, end - 1):
                command = _core.AttitudeThrustCommand(col["roll_cmd"][k], col["pitch_cmd"][k], col["yaw_cmd"][k],
                                                      col["thrust"][k] * weight)
                if not vehicle.advance(command, t[k + 1] - t[k]):
                    failed.append({"t": float(t[start]), "why": vehicle.exit_status})
                    rows = []
                    break
                roll, pitch, _ = vehicle.attitude
                rows.append((k + 1, roll, pitch, *vehicle.velocity))
            for k, roll, pitch, vx, vy, vz in rows:
                times.append(t[k])
                for n, value in zip(SIGNALS, (roll, pitch, vx, vy, vz)):
                    simulated[n].append(value)
                    logged[n].append(col[n][k])
            start = end
    logged = {n: np.asarray(v) for n, v in logged.items()}
    simulated = {n: np.asarray(v) for n, v in simulated.items()}
    rms = {n: float(np.sqrt(np.mean((simulated[n] - logged[n]) ** 2))) if len(logged[n]) else None for n in SIGNALS}
    return {"log": tab.path, "windows": windows, "failed": failed, "window_s": WINDOW_S, "rms": rms,
            "_series": {"time": np.asarray(times), "logged": logged, "simulated": simulated}}


def write(result: dict, out_dir) -> list:
    """DIR/replay.json and DIR/figures/replay.png (logged against simulated attitude and velocity)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    (out_dir / "figures").mkdir(parents=True, exist_ok=True)
    write_text(out_dir / "replay.json", json.dumps({k: v for k, v in result.items() if not k.startswith("_")},
                                                   indent=2))
    s = result["_series"]
    fig, axes = plt.subplots(len(SIGNALS), 1, figsize=(11, 10), sharex=True)
    for ax, n in zip(axes, SIGNALS):
        scale, unit = (180 / np.pi, "deg") if n in ("roll", "pitch") else (1.0, "m/s")
        ax.plot(s["time"], s["logged"][n] * scale, "k.", ms=1.5, label="logged")
        ax.plot(s["time"], s["simulated"][n] * scale, "C0.", ms=1.5,
                label=f"simulated (RMS {result['rms'][n] * scale:.2f} {unit})")
        ax.set_ylabel(f"{n} ({unit})")
        ax.legend(loc="upper right", fontsize=8, markerscale=5)
    axes[-1].set_xlabel(f"time in the log (s); {result['window_s']:g} s windows from the logged state")
    fig.suptitle(f"{Path(result['log']).name}: its commands through the simulated vehicle "
                 f"({len(result['failed'])} of {result['windows']} windows ended early)")
    fig.tight_layout()
    path = out_dir / "figures" / "replay.png"
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return [out_dir / "replay.json", path]
