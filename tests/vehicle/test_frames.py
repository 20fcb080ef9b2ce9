"""MAVLink's estimate messages decoded into the core's frames, once, for both links of ``slflc fly``."""

import math

import pytest

from slflc.vehicle import frames
from slflc.vehicle.link import MAV

mav = MAV.MAVLink(None)
NO_COVARIANCE = [math.nan] * 21
YAW_EAST = frames.quaternion_from_euler(0.0, 0.0, math.pi / 2)  # NED: nose to the east


def odometry(child_frame, velocity, q=YAW_EAST, rates=(0.1, 0.2, 0.3)):
    return mav.odometry_encode(2_500_000, MAV.MAV_FRAME_LOCAL_NED, child_frame, 1.0, 2.0, -1.5, q,
                               *velocity, *rates, NO_COVARIANCE, NO_COVARIANCE)


def test_odometry_in_the_local_frame():
    m = frames.decode_estimate(odometry(MAV.MAV_FRAME_LOCAL_NED, (0.5, 0.25, -0.1)))
    assert m.position == (1.0, -2.0, 1.5)
    assert m.velocity == (0.5, -0.25, 0.1)
    assert m.quaternion == pytest.approx(YAW_EAST)
    assert m.rates == pytest.approx((0.1, 0.2, 0.3))  # FRD, as sent
    assert m.stamp == 2.5


def test_odometry_body_velocity_is_rotated_into_the_world():
    # forward at 1 m/s with the nose east: NED (0, 1, 0), the core's (0, -1, 0)
    m = frames.decode_estimate(odometry(MAV.MAV_FRAME_BODY_FRD, (1.0, 0.0, 0.0)))
    assert m.velocity == pytest.approx((0.0, -1.0, 0.0), abs=1e-6)


def test_local_position_and_mocap_poses():
    m = frames.decode_estimate(mav.local_position_ned_encode(1500, 1.0, 2.0, -3.0, 0.1, 0.2, -0.3))
    assert m == frames.EstimateMessage((1.0, -2.0, 3.0), (0.1, -0.2, 0.3), None, None, 1.5)
    m = frames.decode_estimate(mav.att_pos_mocap_encode(3_000_000, YAW_EAST, 1.0, 2.0, -3.0))
    assert m.position == (1.0, -2.0, 3.0) and m.velocity is None and m.rates is None
    assert m.quaternion == pytest.approx(YAW_EAST) and m.stamp == 3.0


def test_vision_position_estimate():
    m = frames.decode_estimate(mav.vision_position_estimate_encode(4_000_000, 1.0, 2.0, -3.0,
                                                                   0.0, 0.0, math.pi / 2))
    assert m.position == (1.0, -2.0, 3.0) and m.velocity is None and m.stamp == 4.0
    assert m.quaternion == pytest.approx(YAW_EAST)


def test_other_messages_are_not_estimates():
    assert frames.decode_estimate(mav.heartbeat_encode(2, 12, 0, 0, 0)) is None


def test_nan_passes_through_for_the_runtime_to_reject():
    m = frames.decode_estimate(mav.local_position_ned_encode(0, math.nan, 0.0, 0.0, 0.0, 0.0, 0.0))
    assert math.isnan(m.position[0])


def test_attitude_to_mavlink_is_undone_by_the_runtimes_maps():
    euler, rates = frames.attitude_to_mavlink(0.1, 0.2, 0.3, (0.4, 0.5, 0.6))
    assert euler == (0.1, -0.2, -0.3) and rates == (0.4, -0.5, -0.6)
    assert frames.attitude_ned_to_core(*euler) == (0.1, 0.2, 0.3)
    assert frames.rates_frd_to_core(*rates) == (0.4, 0.5, 0.6)


@pytest.fixture
def runtime(tmp_path):
    from slflc.vehicle.runtime import OffboardRuntime, RuntimeOptions
    from slflc.scenario.schema import Scenario

    rt = OffboardRuntime(Scenario(), RuntimeOptions(connection="udpin:127.0.0.1:0",
                                                    log_path=str(tmp_path / "x.csv"), quiet=True))
    yield rt
    rt.log.close()
    rt.link.close()


def test_the_autopilots_odometry_gives_position_velocity_attitude_and_rates(runtime):
    runtime.take_autopilot([odometry(MAV.MAV_FRAME_BODY_FRD, (1.0, 0.0, 0.0))])
    e = runtime.estimate
    assert e.position == (1.0, -2.0, 1.5) and e.velocity == pytest.approx((0.0, -1.0, 0.0), abs=1e-6)
    assert e.attitude == pytest.approx((0.0, 0.0, -math.pi / 2))  # core yaw is -NED yaw
    assert e.rates == pytest.approx((0.1, -0.2, -0.3)) and e.stamp == 2.5


def test_the_mocap_odometry_leaves_the_rates_alone(runtime):
    runtime.take_mocap([odometry(MAV.MAV_FRAME_LOCAL_NED, (0.5, 0.25, -0.1))])
    e = runtime.estimate
    assert e.position == (1.0, -2.0, 1.5) and e.velocity == (0.5, -0.25, 0.1)
    assert e.rates == (0.0, 0.0, 0.0)


def test_mocap_poses_get_a_differenced_velocity(runtime):
    runtime.take_mocap([mav.att_pos_mocap_encode(1_000_000, YAW_EAST, 0.0, 0.0, -1.0)])
    assert runtime.estimate.position is None  # one pose: no velocity yet
    runtime.take_mocap([mav.att_pos_mocap_encode(1_010_000, YAW_EAST, 0.01, 0.0, -1.0)])
    e = runtime.estimate
    assert e.position == (0.01, 0.0, 1.0) and e.stamp == pytest.approx(1.01)
    blend = 1.0 - math.exp(-0.01 / runtime.options.mocap_velocity_tau)
    assert e.velocity == pytest.approx((blend * 1.0, 0.0, 0.0))


def test_with_a_mocap_link_the_autopilots_estimate_is_ignored(runtime):
    runtime.mocap = object()  # any link: take_autopilot only asks whether there is one
    runtime.take_autopilot([mav.local_position_ned_encode(1500, 1.0, 2.0, -3.0, 0.0, 0.0, 0.0)])
    assert runtime.estimate.position is None
    runtime.mocap = None
    runtime.take_autopilot([mav.local_position_ned_encode(1500, 1.0, 2.0, -3.0, 0.0, 0.0, 0.0)])
    assert runtime.estimate.position == (1.0, -2.0, 3.0)


def test_vision_position_estimates_fly_the_mocap_path(runtime):
    """VISION_POSITION_ESTIMATE stamps its time in `usec` (not `time_usec`, as ATT_POS_MOCAP)."""
    for usec, x in ((1_000_000, 0.0), (1_010_000, 0.01)):
        runtime.take_mocap([mav.vision_position_estimate_encode(usec, x, 0.0, -1.0, 0.0, 0.0, 0.0)])
    assert runtime.estimate.position == (0.01, 0.0, 1.0)
    assert runtime.estimate.stamp == pytest.approx(1.01)
