"""MAVProxy (a stock ground station, its own pymavlink link and its ``wp`` module) against
``slflc sitl`` on loopback: a waypoint file loaded, listed back, the current item set, the mission
flown in AUTO to its return and landing, and the mission cleared; for both flavours.

MAVProxy's ``mode NAME`` cannot set a PX4 mode (pymavlink passes its (base, main, sub) tuple as
one float), so on the PX4 flavour the test sends DO_SET_MODE with ``long``, as a PX4 user of
MAVProxy must."""

from __future__ import annotations

import math
import queue
import shutil
import subprocess
import sys
import threading
import time

import pytest

from slflc.vehicle.sitl import EARTH_RADIUS, ORIGIN
from loopback import ends_with_the_tests, free_port

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(180)]
if shutil.which("mavproxy.py") is None:
    pytest.skip("MAVProxy is not installed (pip install MAVProxy)", allow_module_level=True)


def waypoint_file(path, flavour: str) -> int:
    """A QGC WPL 110 file: take-off to 3 m, three waypoints, return to launch; for ArduPilot
    after its home (item 0), which it keeps and does not fly. Returns the first item flown."""
    def lat_lon(north, east):
        return (ORIGIN[0] + math.degrees(north / EARTH_RADIUS),
                ORIGIN[1] + math.degrees(east / (EARTH_RADIUS * math.cos(math.radians(ORIGIN[0])))))
    rows = [(3, 22, 0.0, 0.0, 0.0, 3.0)]  # frame, command, param2, lat, lon, alt
    for n, e in [(4.0, 0.0), (4.0, 4.0), (0.0, 4.0)]:
        rows.append((3, 16, 0.5, *lat_lon(n, e), 3.0))
    rows.append((2, 20, 0.0, 0.0, 0.0, 0.0))
    first = 1 if flavour == "ardupilot" else 0
    if first:
        rows.insert(0, (0, 16, 0.0, ORIGIN[0], ORIGIN[1], ORIGIN[2]))
    lines = ["QGC WPL 110"] + [
        f"{i}\t{int(i == first)}\t{frame}\t{command}\t0\t{p2}\t0\t0\t{lat:.7f}\t{lon:.7f}\t{alt}\t1"
        for i, (frame, command, p2, lat, lon, alt) in enumerate(rows)]
    path.write_text("\n".join(lines) + "\n")
    return first


class MavProxy:
    def __init__(self, tmp_path, flavour: str):
        port = free_port()
        self.sitl = subprocess.Popen(
            [sys.executable, "-m", "slflc.cli", "sitl", "--connection", f"udpout:127.0.0.1:{port}",
             "--autopilot", flavour, "--on-ground", "--speed", "2"],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            preexec_fn=ends_with_the_tests)
        self.proxy = subprocess.Popen(
            ["mavproxy.py", f"--master=udpin:127.0.0.1:{port}", f"--state-basedir={tmp_path}"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            bufsize=1, preexec_fn=ends_with_the_tests)
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proxy.stdout:
            self.lines.put(line.rstrip())

    def expect(self, text: str, timeout: float = 20.0) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.2)
            except queue.Empty:
                continue
            self.seen.append(line)
            if text in line:
                return line
        raise AssertionError(f"MAVProxy never printed {text!r}; it printed:\n" + "\n".join(self.seen[-40:]))

    def send(self, command: str) -> None:
        self.proxy.stdin.write(command + "\n")
        self.proxy.stdin.flush()

    def close(self) -> str:
        self.proxy.kill()  # MAVProxy's console does not end on SIGTERM
        self.proxy.wait(timeout=10)
        self.sitl.terminate()
        out, _ = self.sitl.communicate(timeout=10)
        return out


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_wp_load_list_fly_and_clear(tmp_path, flavour):
    plan = tmp_path / "square.txt"
    first = waypoint_file(plan, flavour)
    count = first + 5
    m = MavProxy(tmp_path, flavour)
    try:
        m.expect("online system 1")
        m.send(f"wp load {plan}")
        m.expect("Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
        m.send("wp list")
        m.expect(f"Requesting {count} waypoints")
        takeoff = m.expect("22 3 ")
        assert "3.000000" in takeoff  # the take-off altitude came back
        m.expect("20 2 ")
        m.send(f"wp set {first + 2}")
        m.expect("DO_SET_MISSION_CURRENT: ACCEPTED")
        m.send(f"wp set {first}")
        m.expect("DO_SET_MISSION_CURRENT: ACCEPTED")
        # fly it: arm, take off through the plan's take-off item, return and land
        m.send("arm throttle force")
        m.expect("ARMED")
        if flavour == "px4":
            m.send("long DO_SET_MODE 1 4 4")  # custom mode: AUTO.MISSION
        else:
            m.send("mode AUTO")
        m.expect("DO_SET_MODE: ACCEPTED")
        for seq in range(first + 1, count):  # MAVProxy says each new current item
            m.expect(f"waypoint {seq}", 60.0)
        m.expect("DISARMED", 60.0)
        m.send("wp clear")
        m.expect("Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
        m.send("wp list")
        m.expect("Requesting 0 waypoints")
    finally:
        out = m.close()
        assert "crashed" not in out and "diverged" not in out, out
