"""The simulated autopilot flies its own manoeuvres: every compass direction at 2, 5 and 10 m, on
every airframe, in both flavours, as a ground station's go-to (MAV_CMD_DO_REPOSITION as
COMMAND_INT, MAVSDK's goto_location) and as offboard / guided position set-points
(SET_POSITION_TARGET_LOCAL_NED, MAVSDK's set_position_ned). Each must stay within the total tilt
limit the scenario declares and end at its target.

The messages are encoded and decoded by pymavlink as a client sends them, and handed to the
simulator in-process, one simulated period at a time; the real-time MAVSDK flights are in
test_mavsdk.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slflc import _core
from slflc.vehicle import modes
from slflc.vehicle.link import MAV
from slflc.vehicle.sitl import EARTH_RADIUS, ORIGIN, SETPOINT_MODES, SimulatedAutopilot, SitlOptions
from slflc.scenario import AIRFRAMES, parse_scenario

DIRECTIONS = range(0, 360, 45)  # deg from north, clockwise (north, north-east, east, ...)
DISTANCES = (2.0, 5.0, 10.0)
HEIGHT = 1.5
GCS = MAV.MAVLink(None, srcSystem=255, srcComponent=190)


def as_received(msg):
    return GCS.decode(bytearray(msg.pack(GCS)))


def simulator(airframe: str, flavour: str) -> SimulatedAutopilot:
    scenario = parse_scenario({"trajectory": {"kind": "hover", "center": [0.0, 0.0, HEIGHT]},
                               "vehicle": {"airframe": airframe}})
    # the link only sends (to a port nobody reads); the test hands messages over itself
    return SimulatedAutopilot(scenario, SitlOptions(connection="udpout:127.0.0.1:9", autopilot=flavour))


def goto(sim, north: float, east: float) -> None:
    lat = ORIGIN[0] + math.degrees(north / EARTH_RADIUS)
    lon = ORIGIN[1] + math.degrees(east / (EARTH_RADIUS * math.cos(math.radians(ORIGIN[0]))))
    sim.handle(as_received(GCS.command_int_encode(
        1, 1, MAV.MAV_FRAME_GLOBAL, MAV.MAV_CMD_DO_REPOSITION, 0, 0, -1, 0, 0, math.nan,
        int(round(lat * 1e7)), int(round(lon * 1e7)), ORIGIN[2] + HEIGHT)))


def position_setpoint(sim, north: float, east: float) -> None:
    mask = 0b1101_1111_1000  # position only: velocity, acceleration, yaw and yaw rate ignored
    sim.handle(as_received(GCS.set_position_target_local_ned_encode(
        0, 1, 1, MAV.MAV_FRAME_LOCAL_NED, mask, north, east, -HEIGHT, 0, 0, 0, 0, 0, 0, 0, 0)))


def fly_to(airframe: str, flavour: str, how: str, bearing_deg: float, distance: float) -> dict:
    sim = simulator(airframe, flavour)
    try:
        north = distance * math.cos(math.radians(bearing_deg))
        east = distance * math.sin(math.radians(bearing_deg))
        if how == "goto":
            goto(sim, north, east)
        else:
            position_setpoint(sim, north, east)
            mode = "offboard" if flavour == "px4" else "guided"
            assert mode in SETPOINT_MODES[sim.autopilot]
            sim.handle(as_received(modes.set_mode_command(GCS, 1, 1, sim.autopilot, mode)))
            assert sim.mode == mode
        tilt, alive = 0.0, True
        for k in range(int(100 * (distance / 2.0 + 6.0))):
            if how == "setpoint" and k % 10 == 0:  # a set-point stream at 10 Hz
                position_setpoint(sim, north, east)
            alive = sim.advance()
            if not alive:
                break
            tilt = max(tilt, math.degrees(_core.total_tilt(*sim.vehicle.attitude[:2])))
        target = (north, -east, HEIGHT)  # the core's frame: x north, y west, z up
        return {"alive": alive, "crash": sim.crashed, "tilt_deg": tilt,
                "miss_m": math.dist(sim.vehicle.position, target),
                "tilt_limit_deg": sim.scenario.controller.tilt_max_deg}
    finally:
        sim.link.close()


@pytest.mark.parametrize("how", ["goto", "setpoint"])
@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
@pytest.mark.parametrize("airframe", AIRFRAMES)
def test_every_compass_direction_within_the_tilt_limit(airframe, flavour, how):
    failures = []
    for distance in DISTANCES:
        for bearing in DIRECTIONS:
            r = fly_to(airframe, flavour, how, bearing, distance)
            if not r["alive"] or r["tilt_deg"] > r["tilt_limit_deg"] or r["miss_m"] > 0.1:
                failures.append((bearing, distance, r))
    assert not failures, failures


def test_the_rear_rotor_does_not_lose_pitch_authority_at_full_thrust():
    """The cause of the southward crash: at the collective limit, the tricopter's mixer kept the
    thrust and scaled the pitch torque to nothing, so a pitch-up that had to be stopped was not.
    With roll and pitch first (PX4's priority), the full pitch torque is met by less thrust."""
    sim = simulator("tricopter", "px4")
    try:
        # a far target straight south with a hold controller free to saturate: the old way of
        # approaching it (a 3 m step), which tilted past 80 deg within 1.2 s
        p = _core.TargetApproachParams()
        p.horizontal_speed, p.horizontal_acceleration = 1e3, 1e3
        sim.approach = _core.TargetApproach(p)
        sim.approach.reset(sim.vehicle.position, sim.vehicle.velocity)
        sim.target = [-3.0, 0.0, HEIGHT]
        tilts = []
        for _ in range(400):
            assert sim.advance(), sim.crashed
            tilts.append(math.degrees(_core.total_tilt(*sim.vehicle.attitude[:2])))
        assert max(tilts) < sim.scenario.controller.tilt_max_deg + 5.0
        assert np.allclose(sim.vehicle.position, (-3.0, 0.0, HEIGHT), atol=0.1)
    finally:
        sim.link.close()


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
@pytest.mark.parametrize("airframe", AIRFRAMES)
def test_a_move_that_climbs_too_stays_within_the_tilt_limit(airframe, flavour):
    """From an outside review: offboard from (-2 N, +1 E, 0.5 m up) to (0, 0, 2.4 m), a climb
    beside the move, tilted a quadrotor to 46.7 deg (its allocation kept the collective and
    scaled the roll and pitch torques; the climb's acceleration excited the hold)."""
    scenario = parse_scenario({"trajectory": {"kind": "hover", "center": [-2.0, -1.0, 0.5]},
                               "vehicle": {"airframe": airframe}})
    sim = SimulatedAutopilot(scenario, SitlOptions(connection="udpout:127.0.0.1:9", autopilot=flavour))
    try:
        mask = 0b1101_1111_1000
        target = GCS.set_position_target_local_ned_encode(0, 1, 1, MAV.MAV_FRAME_LOCAL_NED, mask, 0.0,
                                                          0.0, -2.4, 0, 0, 0, 0, 0, 0, 0, 0)
        sim.handle(as_received(target))
        mode = "offboard" if flavour == "px4" else "guided"
        sim.handle(as_received(modes.set_mode_command(GCS, 1, 1, sim.autopilot, mode)))
        tilt = 0.0
        for k in range(800):
            if k % 10 == 0:
                sim.handle(as_received(target))
            assert sim.advance(), sim.crashed
            tilt = max(tilt, math.degrees(_core.total_tilt(*sim.vehicle.attitude[:2])))
        assert tilt < sim.scenario.controller.tilt_max_deg, tilt
        assert math.dist(sim.vehicle.position, (0.0, 0.0, 2.4)) < 0.1
    finally:
        sim.link.close()

