"""Conformance of `slflc sitl` against a real MAVLink client: MAVSDK-Python (its native library
with its own MAVLink stack), for the PX4 and the ArduPilot flavour. One simulated vehicle per
flavour, starting on the ground, flown through a stock MAVSDK session in order: discovery,
telemetry, parameters, arming and takeoff, goto_location, offboard attitude and attitude-rate
control, stop into hold, landing and disarming."""

import math
import subprocess
import sys
import time

import pytest

mavsdk = pytest.importorskip("mavsdk")
from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.action import Action  # noqa: E402
from mavsdk.plugins.info import Info  # noqa: E402
from mavsdk.plugins.offboard import Attitude, AttitudeRate, Offboard  # noqa: E402
from mavsdk.plugins.param import Param  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode, LandedState, Telemetry  # noqa: E402

from loopback import ends_with_the_tests, free_port, wait_for  # noqa: E402

pytestmark = [pytest.mark.timeout(60), pytest.mark.realtime]


class Session:
    def __init__(self, flavour: str):
        self.flavour = flavour
        port = free_port()
        self.sitl = subprocess.Popen(
            [sys.executable, "-m", "slflc.cli", "sitl", "--connection", f"udpout:127.0.0.1:{port}",
             "--autopilot", flavour, "--on-ground"],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            preexec_fn=ends_with_the_tests)
        mavsdk.log_subscribe(lambda *args: None)  # keep MAVSDK's console quiet
        self.sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        self.sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        self.system = self.sdk.first_autopilot(15.0)
        if self.system is not None:
            self.telemetry = Telemetry(self.system)
            self.action = Action(self.system)
            self.offboard = Offboard(self.system)
            self.param = Param(self.system)
            self.info = Info(self.system)

    def close(self) -> str:
        self.sitl.terminate()
        out, _ = self.sitl.communicate(timeout=10)
        self.sdk.destroy()
        return out


@pytest.fixture(scope="module", params=["px4", "ardupilot"])
def session(request):
    s = Session(request.param)
    yield s
    print(s.close())


def test_discovery(session):
    assert session.system is not None, "MAVSDK found no autopilot"
    assert session.system.is_connected()
    assert session.system.has_autopilot()
    version = session.info.get_version()
    assert version.flight_sw_major == (1 if session.flavour == "px4" else 4)


def test_telemetry_on_the_ground(session):
    t = session.telemetry
    home = wait_for(lambda: (h := t.home()) and h.latitude_deg != 0.0 and h)
    assert home.latitude_deg == pytest.approx(47.397742, abs=1e-6)
    health = wait_for(lambda: (h := t.health()).is_armable and h)
    assert health.is_local_position_ok and health.is_global_position_ok and health.is_home_position_ok
    assert t.landed_state() == LandedState.ON_GROUND and not t.in_air() and not t.armed()
    position = t.position()
    assert position.relative_altitude_m == pytest.approx(0.06, abs=0.02)
    assert math.isfinite(t.attitude_euler().yaw_deg)
    assert t.battery().remaining_percent > 90
    expected = FlightMode.POSCTL if session.flavour == "px4" else FlightMode.HOLD
    assert t.flight_mode() == expected


def test_parameters_get_and_set(session):
    p = session.param
    if session.flavour == "px4":
        assert p.get_param_float("MPC_THR_HOVER") == pytest.approx(0.5)
        assert p.get_param_float("COM_OF_LOSS_T") == pytest.approx(1.0)
        assert p.get_param_int("COM_OBL_RC_ACT") == 0
        p.set_param_int("COM_OBL_RC_ACT", 5)  # hold on offboard loss
        assert p.get_param_int("COM_OBL_RC_ACT") == 5
        p.set_param_float("MIS_TAKEOFF_ALT", 2.0)
        assert p.get_param_float("MIS_TAKEOFF_ALT") == pytest.approx(2.0)
    else:
        assert p.get_param_int("GUID_OPTIONS") == 8
        p.set_param_int("GUID_OPTIONS", 8 | 1)
        assert p.get_param_int("GUID_OPTIONS") == 9
        assert p.get_param_float("MOT_THST_HOVER") == pytest.approx(0.5)
        p.set_param_float("PILOT_TKOFF_ALT", 200.0)
        assert p.get_param_float("PILOT_TKOFF_ALT") == pytest.approx(200.0)


def test_arm_and_take_off(session):
    t = session.telemetry
    session.action.arm()
    assert wait_for(t.armed)
    session.action.takeoff()
    assert wait_for(t.in_air)
    assert wait_for(lambda: t.position().relative_altitude_m > 1.85, timeout=15.0)
    assert t.position().relative_altitude_m < 2.3  # the takeoff altitude set above, 2 m
    with pytest.raises(mavsdk.MavsdkError):  # no disarming in the air
        session.action.disarm()
    assert t.armed()


def test_goto_location_flies_there_and_holds(session):
    t = session.telemetry
    here = t.position()
    north = 3.0 / 6378137.0 * 180.0 / math.pi  # 3 m north, in degrees of latitude
    start = t.position_velocity_ned().position.north_m
    session.action.goto_location(here.latitude_deg + north, here.longitude_deg,
                                 here.absolute_altitude_m, float("nan"))
    assert wait_for(lambda: abs(t.position_velocity_ned().position.north_m - start - 3.0) < 0.1,
                    timeout=15.0)
    assert t.flight_mode() == FlightMode.HOLD


def test_offboard_attitude_tilt_accelerates_the_right_way(session):
    t, off = session.telemetry, session.offboard
    off.set_attitude(Attitude(0.0, 0.0, 0.0, 0.5))
    off.start()
    assert wait_for(lambda: t.flight_mode() == FlightMode.OFFBOARD)
    off.set_attitude(Attitude(0.0, -6.0, 0.0, 0.52))  # nose down: accelerate north
    time.sleep(1.2)
    v = t.velocity_ned()
    assert v.north_m_s > 0.5 and abs(v.east_m_s) < 0.3 * v.north_m_s
    off.set_attitude(Attitude(6.0, 0.0, 0.0, 0.52))  # right wing down: accelerate east
    east_before = t.velocity_ned().east_m_s
    time.sleep(1.0)
    assert t.velocity_ned().east_m_s - east_before > 0.5


def test_offboard_attitude_rate_turns_the_vehicle(session):
    t, off = session.telemetry, session.offboard
    yaw0 = t.attitude_euler().yaw_deg
    off.set_attitude_rate(AttitudeRate(0.0, 0.0, 20.0, 0.5))  # type_mask 128: rates, no attitude
    time.sleep(1.5)
    turned = (t.attitude_euler().yaw_deg - yaw0 + 180.0) % 360.0 - 180.0
    assert 15.0 < turned < 40.0  # about 20 deg/s for 1.5 s, less the attitude loop's lag
    roll, pitch = t.attitude_euler().roll_deg, t.attitude_euler().pitch_deg
    assert abs(roll) < 8.0 and abs(pitch) < 8.0  # not "level, heading north" nor tumbling


def test_stop_offboard_into_hold(session):
    t = session.telemetry
    session.offboard.stop()
    assert wait_for(lambda: t.flight_mode() == FlightMode.HOLD, timeout=5.0)
    assert t.in_air()


def test_land_and_disarm(session):
    t = session.telemetry
    session.action.land()
    assert wait_for(lambda: t.landed_state() == LandedState.ON_GROUND, timeout=20.0), \
        (vars(t.position_velocity_ned().position), t.position().relative_altitude_m, t.flight_mode())
    assert wait_for(lambda: not t.armed(), timeout=5.0)
    assert not t.in_air()
    time.sleep(0.5)
    assert session.sitl.poll() is None  # the simulator keeps serving on the ground
