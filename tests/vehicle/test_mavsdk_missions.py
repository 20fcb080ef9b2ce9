"""MAVSDK-Python (its own MAVLink stack) flies missions and compass moves against `slflc sitl`,
over UDP on loopback, for both flavours: a 5-waypoint mission with return to launch through the
mission plugin (upload, download, start, progress, finish, landing), and moves in the eight
compass directions on every airframe through goto_location and offboard position set-points,
each within the total tilt limit. The simulator runs at four times real time."""

from __future__ import annotations

import math
import subprocess
import sys
import threading
import time

import pytest

mavsdk = pytest.importorskip("mavsdk")
from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.action import Action  # noqa: E402
from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan  # noqa: E402
from mavsdk.plugins.offboard import Offboard, PositionNedYaw  # noqa: E402
from mavsdk.plugins.telemetry import LandedState, Telemetry  # noqa: E402

from slflc.scenario import AIRFRAMES  # noqa: E402
from loopback import ends_with_the_tests, free_port, wait_for  # noqa: E402

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(240)]
SPEED = 4.0          # simulated seconds per wall second
TILT_LIMIT_DEG = 35.0  # the default scenario's [controller] tilt_max_deg
EARTH_RADIUS = 6378137.0


class Session:
    def __init__(self, flavour: str, airframe: str = "tricopter"):
        port = free_port()
        self.sitl = subprocess.Popen(
            [sys.executable, "-m", "slflc.cli", "sitl", "--connection", f"udpout:127.0.0.1:{port}",
             "--autopilot", flavour, "--on-ground", "--speed", str(SPEED), "--airframe", airframe],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            preexec_fn=ends_with_the_tests)
        mavsdk.log_subscribe(lambda *args: None)
        self.sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        self.sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        self.system = self.sdk.first_autopilot(20.0)
        assert self.system is not None, "MAVSDK found no autopilot"
        self.telemetry, self.action = Telemetry(self.system), Action(self.system)
        self.mission, self.offboard = Mission(self.system), Offboard(self.system)
        assert wait_for(lambda: self.telemetry.health().is_armable, timeout=20.0)
        # MAVSDK's position is NaN until the first GLOBAL_POSITION_INT arrives (on a busy host
        # that can be after the vehicle reports itself armable)
        assert wait_for(lambda: math.isfinite(self.telemetry.position().latitude_deg), timeout=20.0)
        self.home = self.telemetry.position()
        self.track: list[tuple] = []  # (north, east, down, tilt deg) sampled at 20 Hz
        self._sampling = True
        self._sampler = threading.Thread(target=self._sample, daemon=True)
        self._sampler.start()

    def _sample(self):
        while self._sampling:
            p = self.telemetry.position_velocity_ned().position
            a = self.telemetry.attitude_euler()
            tilt = math.degrees(math.acos(min(1.0, math.cos(math.radians(a.roll_deg)) *
                                              math.cos(math.radians(a.pitch_deg)))))
            self.track.append((p.north_m, p.east_m, p.down_m, tilt))
            time.sleep(0.05)

    def global_of(self, north: float, east: float) -> tuple[float, float]:
        lat = self.home.latitude_deg + math.degrees(north / EARTH_RADIUS)
        lon = self.home.longitude_deg + math.degrees(
            east / (EARTH_RADIUS * math.cos(math.radians(self.home.latitude_deg))))
        return lat, lon

    def take_off(self):
        self.action.arm()
        self.action.takeoff()
        assert wait_for(lambda: self.telemetry.position().relative_altitude_m > 2.0, timeout=20.0)

    def ned(self) -> tuple[float, float, float]:
        p = self.telemetry.position_velocity_ned().position
        return p.north_m, p.east_m, p.down_m

    def close(self) -> str:
        self._sampling = False
        self._sampler.join(timeout=2.0)
        self.sitl.terminate()
        out, _ = self.sitl.communicate(timeout=10)
        self.sdk.destroy()
        return out


def waypoint(s: Session, north: float, east: float, up: float) -> MissionItem:
    lat, lon = s.global_of(north, east)
    nan = float("nan")
    return MissionItem(lat, lon, up, 2.0, False, nan, nan, MissionItem.CameraAction.NONE, 0.0, nan,
                       1.0, nan, nan, MissionItem.VehicleAction.NONE)


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_a_five_waypoint_mission_with_return_to_launch(flavour):
    s = Session(flavour)
    try:
        corners = [(6.0, 0.0, 3.0), (6.0, 6.0, 3.0), (0.0, 6.0, 4.0), (-4.0, 2.0, 3.0), (-4.0, -3.0, 3.0)]
        items = [waypoint(s, *c) for c in corners]
        if flavour == "ardupilot":
            # ArduPilot keeps its home in item 0 and flies from item 1 (the simulator does the
            # same): an ArduPilot user of MAVSDK's mission plugin puts a placeholder first
            items.insert(0, waypoint(s, 0.0, 0.0, 3.0))
        s.mission.set_return_to_launch_after_mission(True)
        s.mission.upload_mission(MissionPlan(items))
        downloaded = s.mission.download_mission().mission_items
        assert len(downloaded) == len(items)
        for sent, back in zip(items, downloaded):
            assert back.latitude_deg == pytest.approx(sent.latitude_deg, abs=1e-7)
            assert back.longitude_deg == pytest.approx(sent.longitude_deg, abs=1e-7)
            assert back.relative_altitude_m == pytest.approx(sent.relative_altitude_m, abs=1e-3)
        s.take_off()
        s.mission.start_mission()
        progress = set()
        finished = wait_for(lambda: progress.add(s.mission.mission_progress().current)
                            or s.mission.is_mission_finished(), timeout=60.0, period=0.2)
        assert finished, (s.mission.mission_progress(), s.telemetry.flight_mode())
        assert len(progress) >= 3  # the progress moved on item by item
        assert wait_for(lambda: s.telemetry.landed_state() == LandedState.ON_GROUND, timeout=40.0)
        assert wait_for(lambda: not s.telemetry.armed(), timeout=10.0)
        north, east, _ = s.ned()
        assert math.hypot(north, east) < 0.5  # back home
        for n, e, up in corners:  # every waypoint was flown through, at its height
            closest = min(math.dist((n, e, -up), p[:3]) for p in s.track)
            assert closest < 1.2, ((n, e, up), closest)
        assert max(p[3] for p in s.track) < TILT_LIMIT_DEG
    finally:
        print(s.close())


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
@pytest.mark.parametrize("airframe", AIRFRAMES)
def test_compass_moves_through_goto_and_offboard_within_the_tilt_limit(airframe, flavour):
    """Eight 5 m moves, out from the take-off point and back: even bearings by goto_location,
    odd ones by offboard set_position_ned (the same moves the in-process test flies at 2, 5 and
    10 m in every direction and both ways)."""
    s = Session(flavour, airframe)
    try:
        s.take_off()
        altitude = s.telemetry.position().absolute_altitude_m
        down = s.ned()[2]
        for bearing in range(0, 360, 45):
            n, e = 5.0 * math.cos(math.radians(bearing)), 5.0 * math.sin(math.radians(bearing))
            for target in ((n, e), (0.0, 0.0)):
                if bearing % 90 == 0:
                    s.action.goto_location(*s.global_of(*target), altitude, float("nan"))
                else:
                    s.offboard.set_position_ned(PositionNedYaw(target[0], target[1], down, 0.0))
                    if target != (0.0, 0.0) or not s.offboard.is_active():
                        s.offboard.start()
                reached = wait_for(lambda: math.dist(s.ned()[:2], target) < 0.2, timeout=20.0)
                assert reached, (bearing, target, s.ned())
            if s.offboard.is_active():
                s.offboard.stop()
        tilt = max(p[3] for p in s.track)
        assert tilt < TILT_LIMIT_DEG, tilt
    finally:
        out = s.close()
        assert "diverged" not in out and "crashed" not in out, out
