"""The MAVLink mission protocol of ``slflc sitl`` (https://mavlink.io/en/services/mission.html),
in-process: messages encoded and decoded by pymavlink as a ground station sends them, what the
simulator answers read back the same way; then a mission flown to its end.

The real clients (MAVSDK's mission plugin and MAVProxy's ``wp`` commands) fly against the
simulator over UDP in test_mavsdk.py and test_mavproxy.py."""

from __future__ import annotations

import math

import pytest

from slflc.vehicle import mission as mission_protocol
from slflc.vehicle.link import MAV
from slflc.vehicle.sitl import EARTH_RADIUS, ORIGIN, SimulatedAutopilot, SitlOptions
from slflc.scenario import parse_scenario

GCS = MAV.MAVLink(None, srcSystem=255, srcComponent=190)
RELATIVE = MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


class Simulator:
    """The simulated autopilot with its sent messages collected (decoded as a client would)."""

    def __init__(self, flavour: str = "px4", on_ground: bool = False):
        scenario = parse_scenario({"trajectory": {"kind": "hover", "center": [0.0, 0.0, 2.0]}})
        self.sim = SimulatedAutopilot(scenario, SitlOptions(connection="udpout:127.0.0.1:9",
                                                            autopilot=flavour, on_ground=on_ground))
        self.sent = []
        self.sim.link.send = lambda msg: self.sent.append(GCS.decode(bytearray(msg.pack(self.sim.link.mav))))

    def close(self):
        self.sim.link.close()

    def give(self, msg):
        self.sim.handle(GCS.decode(bytearray(msg.pack(GCS))))

    def take(self, kind: str) -> list:
        """The messages of `kind` sent since the last call (all kinds are then forgotten)."""
        out = [m for m in self.sent if m.get_type() == kind]
        self.sent.clear()
        return out


@pytest.fixture(params=["px4", "ardupilot"])
def vehicle(request):
    v = Simulator(request.param)
    yield v
    v.close()


def global_item(seq: int, north: float, east: float, up: float, command=MAV.MAV_CMD_NAV_WAYPOINT,
                acceptance: float = 0.5):
    lat = ORIGIN[0] + math.degrees(north / EARTH_RADIUS)
    lon = ORIGIN[1] + math.degrees(east / (EARTH_RADIUS * math.cos(math.radians(ORIGIN[0]))))
    return GCS.mission_item_int_encode(1, 1, seq, RELATIVE, command, 0, 1, 0.0, acceptance, 0.0,
                                       math.nan, int(round(lat * 1e7)), int(round(lon * 1e7)), up)


def upload(v: Simulator, items) -> int:
    """Upload `items` answering each request as it comes; returns the final MISSION_ACK type."""
    v.give(GCS.mission_count_encode(1, 1, len(items), MAV.MAV_MISSION_TYPE_MISSION))
    for _ in range(len(items) + 1):
        requests = [m for m in v.sent if m.get_type() == "MISSION_REQUEST_INT"]
        acks = [m for m in v.sent if m.get_type() == "MISSION_ACK"]
        v.sent.clear()
        if acks:
            return acks[-1].type
        assert len(requests) == 1, requests
        v.give(items[requests[0].seq])
    raise AssertionError("no MISSION_ACK")


def square(first_seq: int = 0) -> list:
    corners = [(4.0, 0.0), (4.0, 4.0), (0.0, 4.0), (-2.0, 0.0), (0.0, 0.0)]
    return [global_item(first_seq + i, n, e, 2.5) for i, (n, e) in enumerate(corners)]


def test_upload_is_acknowledged_and_downloads_back(vehicle):
    items = square()
    assert upload(vehicle, items) == MAV.MAV_MISSION_ACCEPTED
    vehicle.give(GCS.mission_request_list_encode(1, 1, MAV.MAV_MISSION_TYPE_MISSION))
    (count,) = vehicle.take("MISSION_COUNT")
    assert count.count == len(items)
    for seq, sent in enumerate(items):
        vehicle.give(GCS.mission_request_int_encode(1, 1, seq, MAV.MAV_MISSION_TYPE_MISSION))
        (back,) = vehicle.take("MISSION_ITEM_INT")
        assert (back.seq, back.frame, back.command, back.x, back.y, back.z, back.param2) == \
            (seq, sent.frame, sent.command, sent.x, sent.y, pytest.approx(sent.z), pytest.approx(0.5))
    # the float form a legacy client asks for (MISSION_REQUEST -> MISSION_ITEM, degrees)
    vehicle.give(GCS.mission_request_encode(1, 1, 1, MAV.MAV_MISSION_TYPE_MISSION))
    (legacy,) = vehicle.take("MISSION_ITEM")
    assert legacy.x == pytest.approx(items[1].x * 1e-7, abs=4e-6)  # a float32: 0.4 m here


def test_clear_set_current_and_refusals(vehicle):
    assert upload(vehicle, square()) == MAV.MAV_MISSION_ACCEPTED
    vehicle.give(GCS.mission_set_current_encode(1, 1, 3))
    (current,) = vehicle.take("MISSION_CURRENT")
    assert current.seq == 3 and current.total == 5
    vehicle.give(GCS.command_long_encode(1, 1, MAV.MAV_CMD_DO_SET_MISSION_CURRENT, 0, 99, 0, 0, 0, 0, 0, 0))
    (ack,) = vehicle.take("COMMAND_ACK")
    assert ack.result == MAV.MAV_RESULT_DENIED  # no item 99
    vehicle.give(GCS.mission_clear_all_encode(1, 1, MAV.MAV_MISSION_TYPE_MISSION))
    (ack,) = vehicle.take("MISSION_ACK")
    assert ack.type == MAV.MAV_MISSION_ACCEPTED
    vehicle.give(GCS.mission_request_list_encode(1, 1, MAV.MAV_MISSION_TYPE_MISSION))
    assert vehicle.take("MISSION_COUNT")[0].count == 0
    # a mission mode without a mission is refused
    mode = mission_protocol.MISSION_MODE[vehicle.sim.autopilot]
    assert vehicle.sim.set_mode(mode) == MAV.MAV_RESULT_DENIED
    # fence uploads are not supported; their download is empty
    vehicle.give(GCS.mission_count_encode(1, 1, 3, MAV.MAV_MISSION_TYPE_FENCE))
    assert vehicle.take("MISSION_ACK")[0].type == MAV.MAV_MISSION_UNSUPPORTED
    vehicle.give(GCS.mission_request_list_encode(1, 1, MAV.MAV_MISSION_TYPE_FENCE))
    assert vehicle.take("MISSION_COUNT")[0].count == 0
    # too many items, an unsupported frame, a non-finite latitude: refused, mission unchanged
    vehicle.give(GCS.mission_count_encode(1, 1, mission_protocol.MAX_ITEMS + 1, 0))
    assert vehicle.take("MISSION_ACK")[0].type == MAV.MAV_MISSION_NO_SPACE
    bad_frame = GCS.mission_item_int_encode(1, 1, 0, MAV.MAV_FRAME_BODY_FRD, 16, 0, 1, 0, 0, 0, 0, 0, 0, 1.0)
    assert upload(vehicle, [bad_frame]) == MAV.MAV_MISSION_UNSUPPORTED_FRAME
    unknown = GCS.mission_item_int_encode(1, 1, 0, MAV.MAV_FRAME_MISSION, 31999, 0, 1, 0, 0, 0, 0, 0, 0, 0)
    assert upload(vehicle, [unknown]) == MAV.MAV_MISSION_UNSUPPORTED  # no MAV_CMD 31999
    nan_lat = GCS.mission_item_encode(1, 1, 0, MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT, 16, 0, 1, 0, 0, 0, 0,
                                      math.nan, 8.5, 2.0)
    v = vehicle
    v.give(GCS.mission_count_encode(1, 1, 1, 0))
    v.sent.clear()
    v.give(nan_lat)
    assert v.take("MISSION_ACK")[0].type == MAV.MAV_MISSION_INVALID_PARAM5_X
    v.give(GCS.mission_request_list_encode(1, 1, 0))
    assert v.take("MISSION_COUNT")[0].count == 0


def test_a_lost_item_is_requested_again_and_the_upload_given_up(vehicle, monkeypatch):
    clock = [100.0]
    monkeypatch.setattr(mission_protocol.time, "monotonic", lambda: clock[0])
    vehicle.give(GCS.mission_count_encode(1, 1, 2, 0))
    assert [m.seq for m in vehicle.take("MISSION_REQUEST_INT")] == [0]
    for attempt in range(mission_protocol.ITEM_RETRIES - 1):
        clock[0] += mission_protocol.ITEM_TIMEOUT + 0.01
        vehicle.sim.mission.poll(clock[0])
        assert [m.seq for m in vehicle.take("MISSION_REQUEST_INT")] == [0]
    clock[0] += mission_protocol.ITEM_TIMEOUT + 0.01
    vehicle.sim.mission.poll(clock[0])
    assert vehicle.take("MISSION_ACK")[0].type == MAV.MAV_MISSION_OPERATION_CANCELLED


def test_a_mission_is_flown_item_by_item_and_returns_home(vehicle):
    sim = vehicle.sim
    first = sim.mission.first  # ArduPilot's item 0 is home: the plan starts at 1
    items = ([global_item(0, 0.0, 0.0, 0.0)] if first else []) + square(first)
    items.append(GCS.mission_item_int_encode(1, 1, len(items), MAV.MAV_FRAME_MISSION,
                                             MAV.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 1, 0, 0, 0, 0, 0, 0, 0))
    assert upload(vehicle, items) == MAV.MAV_MISSION_ACCEPTED
    mode = mission_protocol.MISSION_MODE[sim.autopilot]
    vehicle.give(GCS.command_long_encode(1, 1, MAV.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0))
    assert sim.mode == mode
    reached, visited = [], []
    for _ in range(6000):  # 60 s
        assert sim.advance(), sim.crashed
        for m in vehicle.take("MISSION_ITEM_REACHED"):
            reached.append(m.seq)
            visited.append(tuple(sim.vehicle.position))
        if sim.landed and not sim.armed:
            break
    assert sim.landed and not sim.armed, sim.events
    assert reached == list(range(first, len(items)))
    corners = [(4.0, 0.0), (4.0, -4.0), (0.0, -4.0), (-2.0, 0.0), (0.0, 0.0)]  # core frame (y west)
    for (x, y), p in zip(corners, visited):
        assert math.dist((x, y, 2.5), p) < 0.5
    assert math.dist(sim.vehicle.position[:2], sim.home[:2]) < 0.3
