"""Flight modes of PX4 and ArduCopter as they appear in HEARTBEAT.custom_mode and in
MAV_CMD_DO_SET_MODE.

PX4 packs its mode as main mode in bits 16-23 and sub mode in bits 24-31 (px4_custom_mode.h);
the AUTO main mode has sub modes (loiter, rtl, land, ...). ArduCopter numbers its modes 0-28.
Names here are lower case: PX4's main modes by their PX4 names (``posctl``, ``offboard``), AUTO's
sub modes by theirs (``loiter``, ``rtl``), ArduCopter's by its own (``guided_nogps``).
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

PX4 = mavlink.MAV_AUTOPILOT_PX4
ARDUPILOT = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA

PX4_MAIN = {"manual": 1, "altctl": 2, "posctl": 3, "auto": 4, "acro": 5, "offboard": 6,
            "stabilized": 7, "rattitude": 8, "simple": 9, "termination": 10,
            "altitude_cruise": 11}
PX4_AUTO_SUB = {"ready": 1, "takeoff": 2, "loiter": 3, "mission": 4, "rtl": 5, "land": 6,
                "follow_target": 8, "precland": 9, "vtol_takeoff": 10}
PX4_POSCTL_SUB = {"orbit": 1, "posctl_slow": 2}

ARDUPILOT_MODES = {"stabilize": 0, "acro": 1, "alt_hold": 2, "auto": 3, "guided": 4, "loiter": 5,
                   "rtl": 6, "circle": 7, "land": 9, "drift": 11, "sport": 13, "flip": 14,
                   "autotune": 15, "poshold": 16, "brake": 17, "throw": 18, "avoid_adsb": 19,
                   "guided_nogps": 20, "smart_rtl": 21, "flowhold": 22, "follow": 23,
                   "zigzag": 24, "systemid": 25, "autorotate": 26, "auto_rtl": 27, "turtle": 28}
ARDUPILOT_THRUST_OPTION = 8  # GUID_OPTIONS bit 3: SET_ATTITUDE_TARGET's thrust is thrust

# What the runtime asks for, per autopilot: the offboard mode and the hand-back modes.
_ROLES = {
    PX4: {"offboard": "offboard", "hold": "loiter", "land": "land"},
    ARDUPILOT: {"offboard": "guided_nogps", "hold": "loiter", "land": "land"},
}


def _px4_main_sub(name: str) -> tuple[int, int] | None:
    if name in PX4_AUTO_SUB:
        return PX4_MAIN["auto"], PX4_AUTO_SUB[name]
    if name in PX4_POSCTL_SUB:
        return PX4_MAIN["posctl"], PX4_POSCTL_SUB[name]
    if name in PX4_MAIN:
        return PX4_MAIN[name], 0
    return None


def custom_mode(autopilot: int, name: str) -> int:
    """HEARTBEAT.custom_mode of a named mode (ValueError for a name the autopilot lacks)."""
    if autopilot == PX4:
        pair = _px4_main_sub(name)
        if pair is None:
            raise ValueError(f"mode: PX4 has no mode {name!r}")
        return (pair[0] << 16) | (pair[1] << 24)
    if name not in ARDUPILOT_MODES:
        raise ValueError(f"mode: ArduCopter has no mode {name!r}")
    return ARDUPILOT_MODES[name]


def px4_custom_mode(name: str) -> int:
    return custom_mode(PX4, name)


def mode_name(autopilot: int, custom: int) -> str:
    """The name of a HEARTBEAT.custom_mode; an unknown number reads as 'px4:MAIN.SUB' or
    'mode:N', never as an error."""
    if autopilot == PX4:
        main, sub = (custom >> 16) & 0xFF, (custom >> 24) & 0xFF
        table = (PX4_AUTO_SUB if main == PX4_MAIN["auto"]
                 else PX4_POSCTL_SUB if main == PX4_MAIN["posctl"] else {})
        for name, number in table.items():
            if number == sub:
                return name
        for name, number in PX4_MAIN.items():
            if number == main and (sub == 0 or main == PX4_MAIN["auto"]):
                return name
        return f"px4:{main}.{sub}"
    for name, number in ARDUPILOT_MODES.items():
        if number == custom:
            return name
    return f"mode:{custom}"


def is_known(name: str) -> bool:
    return not (name.startswith("px4:") or name.startswith("mode:"))


def offboard_mode(autopilot: int) -> str:
    return _ROLES[autopilot]["offboard"]


def role_mode(autopilot: int, role: str) -> str:
    """The mode the runtime asks for in a role: 'offboard', 'hold' or 'land'."""
    return _ROLES[autopilot][role]


def set_mode_command(mav, target_system: int, target_component: int, autopilot: int, name: str):
    """COMMAND_LONG MAV_CMD_DO_SET_MODE for the named mode."""
    flag = float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
    if autopilot == PX4:
        main, sub = _px4_main_sub(name)
    else:
        main, sub = ARDUPILOT_MODES[name], 0
    return mav.command_long_encode(target_system, target_component, mavlink.MAV_CMD_DO_SET_MODE,
                                   0, flag, float(main), float(sub), 0, 0, 0, 0)


def decode_set_mode(autopilot: int, param2: float, param3: float) -> str | None:
    """The mode a MAV_CMD_DO_SET_MODE asks for, or None if it names none."""
    if not (math.isfinite(param2) and math.isfinite(param3)):
        return None
    main, sub = int(param2), int(param3)
    if not (0 <= main <= 255 and 0 <= sub <= 255):
        return None
    if autopilot == PX4:
        name = mode_name(PX4, (main << 16) | (sub << 24))
    else:
        name = mode_name(ARDUPILOT, main)
    return name if is_known(name) else None
