"""The MAVLink mission protocol of ``slflc sitl``: upload, download, clear and set-current, as
PX4 and ArduPilot serve them (https://mavlink.io/en/services/mission.html), and the plan the
simulated autopilot flies in its mission mode (PX4 AUTO.MISSION, ArduCopter AUTO).

The protocol is a :class:`MissionServer` that answers messages and re-requests what does not
arrive; what the vehicle does with an item is :func:`item_goal`. Only the mission type
``MAV_MISSION_TYPE_MISSION`` is stored: a fence or rally upload is refused as unsupported, and
their download is empty. An upload replaces the stored mission only once it is complete and valid.

ArduPilot keeps its home position as item 0 and flies from item 1; PX4 flies from item 0.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from slflc.vehicle import modes
from slflc.vehicle.link import MAV

MAX_ITEMS = 500          # a larger upload is refused (MAV_MISSION_NO_SPACE)
ITEM_TIMEOUT = 1.0       # s of wall time before an item is requested again
ITEM_RETRIES = 5         # requests of one item before the upload is given up
DEFAULT_ACCEPTANCE = 1.0  # m: a waypoint is reached within this distance (when param2 is 0)

#: The mode that flies the mission, per autopilot.
MISSION_MODE = {modes.PX4: "mission", modes.ARDUPILOT: "auto"}

GLOBAL_FRAMES = {MAV.MAV_FRAME_GLOBAL, MAV.MAV_FRAME_GLOBAL_INT}
RELATIVE_FRAMES = {MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
FRAMES = GLOBAL_FRAMES | RELATIVE_FRAMES | {MAV.MAV_FRAME_MISSION}
NAV_COMMANDS = {MAV.MAV_CMD_NAV_WAYPOINT, MAV.MAV_CMD_NAV_TAKEOFF, MAV.MAV_CMD_NAV_LAND,
                MAV.MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV.MAV_CMD_NAV_LOITER_TIME,
                MAV.MAV_CMD_NAV_LOITER_UNLIM}
POSITIONED = {MAV.MAV_CMD_NAV_WAYPOINT, MAV.MAV_CMD_NAV_LOITER_TIME, MAV.MAV_CMD_NAV_LOITER_UNLIM}


@dataclass(frozen=True)
class MissionItem:
    """One item as stored: latitude and longitude in degrees whatever message carried it."""
    seq: int
    frame: int
    command: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    latitude: float
    longitude: float
    altitude: float

    @classmethod
    def from_message(cls, msg) -> "MissionItem":
        scale = 1e-7 if msg.get_type() == "MISSION_ITEM_INT" else 1.0
        return cls(msg.seq, msg.frame, msg.command, msg.autocontinue, msg.param1, msg.param2,
                   msg.param3, msg.param4, msg.x * scale, msg.y * scale, msg.z)

    def problem(self) -> int | None:
        """The MAV_MISSION_RESULT that refuses this item, or None when it may be flown."""
        if self.frame not in FRAMES:
            return MAV.MAV_MISSION_UNSUPPORTED_FRAME
        if self.command not in MAV.enums["MAV_CMD"]:  # a command no dialect names, as PX4 answers
            return MAV.MAV_MISSION_UNSUPPORTED
        if self.command in POSITIONED:
            if not (math.isfinite(self.latitude) and abs(self.latitude) <= 90.0):
                return MAV.MAV_MISSION_INVALID_PARAM5_X
            if not (math.isfinite(self.longitude) and abs(self.longitude) <= 180.0):
                return MAV.MAV_MISSION_INVALID_PARAM6_Y
        if self.command in NAV_COMMANDS and self.command != MAV.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if not (math.isfinite(self.altitude) or self.command == MAV.MAV_CMD_NAV_LAND):
                return MAV.MAV_MISSION_INVALID_PARAM7
        if not all(math.isfinite(p) or math.isnan(p) for p in (self.param1, self.param2,
                                                                self.param3, self.param4)):
            return MAV.MAV_MISSION_INVALID_PARAM1
        return None


@dataclass
class Upload:
    """A transfer from a ground station in progress."""
    partner: tuple[int, int]
    count: int
    items: list
    requested_at: float = -math.inf
    requests: int = 0


class MissionServer:
    """The vehicle's side of the mission protocol.

    Parameters
    ----------
    link : slflc.vehicle.link.Link
        Where answers go (to the peer that sent the request).
    autopilot : int
        ``modes.PX4`` or ``modes.ARDUPILOT``: where the flight starts and how items are numbered.
    event : callable
        Takes one line for the simulator's event log (uploads stored, refused, timed out).
    """

    def __init__(self, link, autopilot: int, event):
        self.link = link
        self.autopilot = autopilot
        self.event = event
        self.items: list[MissionItem] = []
        self.current = self.first
        self.upload: Upload | None = None

    # ---- the plan ---------------------------------------------------------------------------
    @property
    def first(self) -> int:
        """The first item flown: ArduPilot's item 0 is its home."""
        return 1 if self.autopilot == modes.ARDUPILOT else 0

    def flyable(self) -> bool:
        return len(self.items) > self.first

    def current_item(self) -> MissionItem | None:
        return self.items[self.current] if self.first <= self.current < len(self.items) else None

    def finished(self) -> bool:
        return self.flyable() and self.current >= len(self.items)

    def advance(self) -> None:
        """The current item is done: say so and go on to the next."""
        self.link.send(self.link.mav.mission_item_reached_encode(self.current))
        self.set_current(self.current + 1)

    def set_current(self, seq: int) -> None:
        self.current = seq
        self.send_current()

    def restart_if_finished(self) -> None:
        """A finished mission flies again from its start when its mode is entered again."""
        if self.finished():
            self.set_current(self.first)

    def current_message(self):
        """MISSION_CURRENT: the current item, the count and the mission's state."""
        if not self.items:
            state = MAV.MISSION_STATE_NO_MISSION
        elif self.finished():
            state = MAV.MISSION_STATE_COMPLETE
        else:
            state = MAV.MISSION_STATE_ACTIVE
        return self.link.mav.mission_current_encode(
            min(self.current, max(len(self.items) - 1, 0)), total=len(self.items), mission_state=state)

    def send_current(self) -> None:
        self.link.send(self.current_message())

    # ---- messages ---------------------------------------------------------------------------
    def handle(self, msg) -> bool:
        """Answer one mission message; False for any other kind."""
        handler = {"MISSION_COUNT": self.on_count, "MISSION_ITEM_INT": self.on_item,
                   "MISSION_ITEM": self.on_item, "MISSION_REQUEST_LIST": self.on_request_list,
                   "MISSION_REQUEST_INT": self.on_request, "MISSION_REQUEST": self.on_request,
                   "MISSION_CLEAR_ALL": self.on_clear_all, "MISSION_SET_CURRENT": self.on_set_current,
                   "MISSION_ACK": lambda m: None}.get(msg.get_type())
        if handler is None:
            return False
        handler(msg)
        return True

    @staticmethod
    def partner(msg) -> tuple[int, int]:
        return msg.get_srcSystem(), msg.get_srcComponent()

    def ack(self, partner: tuple[int, int], result: int, mission_type: int = MAV.MAV_MISSION_TYPE_MISSION) -> None:
        self.link.send(self.link.mav.mission_ack_encode(*partner, result, mission_type))

    def on_count(self, msg) -> None:
        partner = self.partner(msg)
        if msg.mission_type != MAV.MAV_MISSION_TYPE_MISSION:
            self.ack(partner, MAV.MAV_MISSION_UNSUPPORTED, msg.mission_type)
            return
        if msg.count > MAX_ITEMS:
            self.ack(partner, MAV.MAV_MISSION_NO_SPACE)
            return
        if msg.count == 0:
            self.replace([], partner)
            return
        self.upload = Upload(partner, msg.count, [])
        self.request_next(time.monotonic())

    def request_next(self, now: float) -> None:
        u = self.upload
        u.requested_at, u.requests = now, u.requests + 1
        self.link.send(self.link.mav.mission_request_int_encode(*u.partner, len(u.items),
                                                                MAV.MAV_MISSION_TYPE_MISSION))

    def on_item(self, msg) -> None:
        u = self.upload
        if u is None or msg.mission_type != MAV.MAV_MISSION_TYPE_MISSION:
            return
        if msg.seq != len(u.items):  # a repeat or one out of order: ask again for the one due
            self.request_next(time.monotonic())
            return
        item = MissionItem.from_message(msg)
        problem = item.problem()
        if problem is not None:
            self.upload = None
            self.event(f"mission upload refused at item {msg.seq} (MAV_MISSION_RESULT {problem})")
            self.ack(u.partner, problem)
            return
        u.items.append(item)
        u.requests = 0
        if len(u.items) < u.count:
            self.request_next(time.monotonic())
        else:
            self.upload = None
            self.replace(u.items, u.partner)

    def replace(self, items: list[MissionItem], partner: tuple[int, int]) -> None:
        self.items = list(items)
        self.event(f"mission of {len(items)} items stored" if items else "mission cleared")
        self.ack(partner, MAV.MAV_MISSION_ACCEPTED)
        self.set_current(self.first)

    def poll(self, now: float) -> None:
        """Request again an item that did not arrive; give the upload up after ITEM_RETRIES."""
        u = self.upload
        if u is None or now - u.requested_at < ITEM_TIMEOUT:
            return
        if u.requests >= ITEM_RETRIES:
            self.upload = None
            self.event("mission upload timed out")
            self.ack(u.partner, MAV.MAV_MISSION_OPERATION_CANCELLED)
            return
        self.request_next(now)

    def on_request_list(self, msg) -> None:
        count = len(self.items) if msg.mission_type == MAV.MAV_MISSION_TYPE_MISSION else 0
        self.link.send(self.link.mav.mission_count_encode(*self.partner(msg), count, msg.mission_type))

    def on_request(self, msg) -> None:
        if msg.mission_type != MAV.MAV_MISSION_TYPE_MISSION or not 0 <= msg.seq < len(self.items):
            self.ack(self.partner(msg), MAV.MAV_MISSION_INVALID_SEQUENCE, msg.mission_type)
            return
        i = self.items[msg.seq]
        fields = (i.seq, i.frame, i.command, int(i.seq == self.current), i.autocontinue,
                  i.param1, i.param2, i.param3, i.param4)
        if msg.get_type() == "MISSION_REQUEST_INT":
            self.link.send(self.link.mav.mission_item_int_encode(
                *self.partner(msg), *fields, int(round(i.latitude * 1e7)),
                int(round(i.longitude * 1e7)), i.altitude, MAV.MAV_MISSION_TYPE_MISSION))
        else:
            self.link.send(self.link.mav.mission_item_encode(
                *self.partner(msg), *fields, i.latitude, i.longitude, i.altitude,
                MAV.MAV_MISSION_TYPE_MISSION))

    def on_clear_all(self, msg) -> None:
        if msg.mission_type not in (MAV.MAV_MISSION_TYPE_MISSION, MAV.MAV_MISSION_TYPE_ALL):
            self.ack(self.partner(msg), MAV.MAV_MISSION_ACCEPTED, msg.mission_type)  # none stored
            return
        self.upload = None
        self.replace([], self.partner(msg))

    def on_set_current(self, msg) -> None:
        self.set_current_command(msg.seq)

    def set_current_command(self, seq: float) -> int:
        """MISSION_SET_CURRENT or MAV_CMD_DO_SET_MISSION_CURRENT; returns the MAV_RESULT."""
        if not (math.isfinite(seq) and self.first <= int(seq) < len(self.items)):
            return MAV.MAV_RESULT_DENIED
        self.set_current(int(seq))
        return MAV.MAV_RESULT_ACCEPTED


@dataclass(frozen=True)
class Goal:
    """What the vehicle does for one item: ``kind`` is 'goto' (to ``position``, reached within
    ``acceptance`` m, then held ``hold`` s), 'takeoff' (to ``position``'s height), 'land', 'rtl'
    or 'skip' (an item that moves nothing, done at once)."""
    kind: str
    position: tuple | None = None
    acceptance: float = DEFAULT_ACCEPTANCE
    hold: float = 0.0


def item_goal(item: MissionItem, local, home_altitude_amsl: float, here: tuple) -> Goal:
    """The goal of ``item``; ``local(lat, lon, alt_amsl)`` gives the core-frame position of a
    global one (None if not finite), ``here`` is the vehicle's position.

    Latitude and longitude both 0 mean "where the vehicle is", as both autopilots read them."""
    c = item.command
    if c == MAV.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        return Goal("rtl")
    if c == MAV.MAV_CMD_NAV_LAND:
        return Goal("land")
    if c not in NAV_COMMANDS:
        return Goal("skip")
    altitude = item.altitude + (home_altitude_amsl if item.frame in RELATIVE_FRAMES else 0.0)
    position = local(item.latitude, item.longitude, altitude)
    if position is None or (item.latitude == 0.0 and item.longitude == 0.0):
        position = (here[0], here[1], position[2] if position is not None else here[2])
    if c == MAV.MAV_CMD_NAV_TAKEOFF:
        return Goal("takeoff", (here[0], here[1], position[2]))
    if c == MAV.MAV_CMD_NAV_LOITER_UNLIM:
        return Goal("goto", position, hold=math.inf)
    acceptance = item.param2 if c == MAV.MAV_CMD_NAV_WAYPOINT and item.param2 > 0 else DEFAULT_ACCEPTANCE
    hold = item.param1 if math.isfinite(item.param1) and item.param1 > 0 else 0.0
    return Goal("goto", position, acceptance=acceptance, hold=hold)
