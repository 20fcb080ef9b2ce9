"""Flight modes of PX4 and ArduPilot as they appear in HEARTBEAT.custom_mode."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

PX4 = mavlink.MAV_AUTOPILOT_PX4
ARDUPILOT = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA

# PX4: custom_mode = main_mode << 16 | sub_mode << 24
PX4_MAIN = {"manual": 1, "altctl": 2, "posctl": 3, "auto": 4, "acro": 5, "offboard": 6, "stabilized": 7}
PX4_AUTO_SUB = {"loiter": 3, "land": 6}
# ArduCopter mode numbers
ARDUPILOT_MODES = {"stabilize": 0, "alt_hold": 2, "guided": 4, "loiter": 5, "land": 9,
                   "poshold": 16, "guided_nogps": 20}
ARDUPILOT_THRUST_OPTION = 8  # GUID_OPTIONS bit 3: SET_ATTITUDE_TARGET's thrust is thrust


def px4_custom_mode(name: str) -> int:
    if name in PX4_AUTO_SUB:
        return (PX4_MAIN["auto"] << 16) | (PX4_AUTO_SUB[name] << 24)
    return PX4_MAIN[name] << 16


def mode_name(autopilot: int, custom_mode: int) -> str:
    if autopilot == PX4:
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        if main == PX4_MAIN["auto"]:
            for name, number in PX4_AUTO_SUB.items():
                if number == sub:
                    return name
            return "auto"
        for name, number in PX4_MAIN.items():
            if number == main:
                return name
        return f"px4:{custom_mode}"
    for name, number in ARDUPILOT_MODES.items():
        if number == custom_mode:
            return name
    return f"mode:{custom_mode}"


def offboard_mode(autopilot: int) -> str:
    return "offboard" if autopilot == PX4 else "guided_nogps"


def set_mode_command(mav, target_system: int, autopilot: int, name: str):
    """COMMAND_LONG MAV_CMD_DO_SET_MODE for the named mode."""
    if autopilot == PX4:
        if name in PX4_AUTO_SUB:
            main, sub = PX4_MAIN["auto"], PX4_AUTO_SUB[name]
        else:
            main, sub = PX4_MAIN[name], 0
        params = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub)
    else:
        params = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, ARDUPILOT_MODES[name], 0)
    return mav.command_long_encode(target_system, 1, mavlink.MAV_CMD_DO_SET_MODE, 0,
                                   float(params[0]), float(params[1]), float(params[2]), 0, 0, 0, 0)


def decode_set_mode(autopilot: int, param2: float, param3: float) -> str | None:
    """The mode a MAV_CMD_DO_SET_MODE asks for, or None if unknown."""
    if autopilot == PX4:
        return mode_name(PX4, (int(param2) << 16) | (int(param3) << 24))
    name = mode_name(ARDUPILOT, int(param2))
    return None if name.startswith("mode:") else name
