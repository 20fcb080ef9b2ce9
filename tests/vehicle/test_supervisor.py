"""The runtime's decisions, stepped with a fake clock over every transition."""

import math

import pytest

from slflc.sim.status import FAILED, flight_exit_code
from slflc.vehicle.supervisor import (Action, FlightSupervisor, Phase, SupervisorConfig,
                                      SupervisorInputs)

CONFIG = SupervisorConfig(connect_timeout=10.0, stream_before_switch=1.0, mode_timeout=5.0,
                          mode_retry=0.5, estimate_timeout=0.2, link_timeout=0.5, failsafe="hold")
PERIOD = 0.01


class FakeFlight:
    """A vehicle that answers at every cycle unless told otherwise."""

    def __init__(self, config=CONFIG):
        self.sup = FlightSupervisor(config)
        self.t = 100.0
        self.fields = dict(autopilot_seen=True, position=(0.0, 0.0, 1.5), attitude_known=True,
                           mode="posctl", offboard_mode="offboard")
        self.estimates = True
        self.link = True
        self.decisions = []

    def step(self, **changes):
        self.fields.update(changes)
        self.t += PERIOD
        if self.estimates:
            self.fields["estimate_time"] = self.t
        if self.link:
            self.fields["last_autopilot_message"] = self.t
        d = self.sup.step(SupervisorInputs(now=self.t, clock=self.t, **self.fields))
        self.decisions.append(d)
        return d

    def run_until(self, predicate, limit=2000, **changes):
        for _ in range(limit):
            d = self.step(**changes)
            if predicate(d):
                return d
        raise AssertionError("the condition never came")


def to_offboard(f: FakeFlight):
    d = f.run_until(lambda d: d.request_mode)
    assert f.sup.phase == Phase.requesting
    d = f.step(mode="offboard")
    assert d.entered_offboard and d.action == Action.control
    return d


def test_waits_for_heartbeat_estimate_and_preconditions():
    f = FakeFlight()
    assert f.step(autopilot_seen=False).action == Action.wait
    assert f.step(autopilot_seen=True, ready=False).action == Action.wait  # GUID_OPTIONS unknown
    d = f.step(ready=True)
    assert d.action == Action.stream_neutral and f.sup.phase == Phase.streaming


def test_no_autopilot_within_the_timeout_is_refused():
    f = FakeFlight()
    f.estimates = False
    d = f.run_until(lambda d: d.exit_code is not None, autopilot_seen=False)
    assert d.exit_code == 2 and "no autopilot heartbeat within 10 s" in d.status
    assert f.t - 100.0 == pytest.approx(10.0, abs=0.02)


def test_a_failed_precondition_is_refused_at_once():
    f = FakeFlight()
    d = f.step(refusal="GUID_OPTIONS: is 0")
    assert d.exit_code == 2 and d.action == Action.stop and "GUID_OPTIONS" in d.status


def test_outside_the_geofence_it_never_takes_control():
    f = FakeFlight()
    d = f.step(position=(0.0, 0.0, 6.0))
    assert d.exit_code == 2 and "geofence" in d.status


def test_streams_for_a_second_then_asks_at_the_retry_interval():
    f = FakeFlight()
    f.step()
    start = f.t
    d = f.run_until(lambda d: d.request_mode)
    assert f.t - start == pytest.approx(1.0, abs=PERIOD + 1e-9)
    requests = [f.t]
    for _ in range(150):
        if f.step().request_mode:
            requests.append(f.t)
    assert len(requests) == 4
    assert all(b - a == pytest.approx(0.5, abs=PERIOD + 1e-9) for a, b in zip(requests, requests[1:]))
    assert all(d.action == Action.stream_neutral for d in f.decisions)


def test_mode_not_granted_is_refused_after_the_mode_timeout():
    f = FakeFlight()
    f.run_until(lambda d: d.request_mode)
    asked = f.t
    d = f.run_until(lambda d: d.exit_code is not None)
    assert d.exit_code == 2 and "not granted" in d.status
    assert f.t - asked == pytest.approx(5.0, abs=2 * PERIOD)


def test_mode_denied_is_reported_as_denied():
    f = FakeFlight()
    f.run_until(lambda d: d.request_mode)
    d = f.run_until(lambda d: d.exit_code is not None, mode_denied=True)
    assert d.exit_code == 2 and "denied" in d.status


def test_a_pilot_switching_to_offboard_early_takes_effect_at_once():
    f = FakeFlight()
    f.step()
    d = f.step(mode="offboard")
    assert d.entered_offboard and f.sup.phase == Phase.offboard


def test_offboard_controls_until_the_trajectory_ends_then_holds():
    f = FakeFlight()
    to_offboard(f)
    for _ in range(100):
        assert f.step().action == Action.control
    d = f.step(trajectory_done=True)
    assert (d.action, d.handback, d.exit_code) == (Action.hand_back, "hold", 0)
    after = f.step()  # the machine stays ended
    assert after.action == Action.stop and after.exit_code == 0


@pytest.mark.parametrize("config_failsafe", ["hold", "land"])
def test_estimate_loss_fails_safe_after_the_timeout(config_failsafe):
    config = SupervisorConfig(**{**CONFIG.__dict__, "failsafe": config_failsafe})
    f = FakeFlight(config)
    to_offboard(f)
    f.estimates = False
    lost = f.t
    d = f.run_until(lambda d: d.exit_code is not None)
    assert (d.action, d.handback, d.exit_code) == (Action.hand_back, config_failsafe, 1)
    assert f.t - lost == pytest.approx(0.2, abs=PERIOD + 1e-9)
    assert "no fresh estimate" in d.status


def test_link_loss_with_a_live_external_estimate_fails_safe():
    f = FakeFlight()
    to_offboard(f)
    f.link = False  # the autopilot is silent while the mocap stream keeps the estimate fresh
    lost = f.t
    d = f.run_until(lambda d: d.exit_code is not None)
    assert d.exit_code == 1 and "no message from the autopilot" in d.status
    assert f.t - lost == pytest.approx(0.5, abs=PERIOD + 1e-9)


def test_leaving_the_geofence_lands():
    f = FakeFlight()
    to_offboard(f)
    d = f.step(position=(5.2, 0.0, 1.5))
    assert (d.action, d.handback, d.exit_code) == (Action.hand_back, "land", 1)


def test_pilot_leaving_offboard_stops_commanding_at_once_without_asking_anything():
    f = FakeFlight()
    to_offboard(f)
    d = f.step(mode="posctl")
    assert (d.action, d.exit_code) == (Action.stop, 0) and "pilot took control" in d.status


@pytest.mark.parametrize("phase", ["waiting", "streaming", "requesting", "offboard"])
def test_a_signal_ends_every_phase_and_hands_back_once_control_was_asked_for(phase):
    f = FakeFlight()
    if phase == "waiting":
        f.fields["autopilot_seen"] = False
    elif phase == "streaming":
        f.step()
    elif phase == "requesting":
        f.run_until(lambda d: d.request_mode)
    else:
        to_offboard(f)
    d = f.step(signal="SIGTERM")
    assert d.exit_code == 0 and "SIGTERM" in d.status
    expected = Action.hand_back if phase in ("requesting", "offboard") else Action.stop
    assert d.action == expected


def test_checks_come_in_safety_order():
    """A signal outranks a lost estimate, which outranks the geofence and the mode."""
    f = FakeFlight()
    to_offboard(f)
    f.estimates = False
    f.fields["estimate_time"] = -math.inf
    d = f.step(signal="SIGINT", position=(9.0, 0.0, 1.5), mode="posctl")
    assert d.handback == "hold" and "SIGINT" in d.status


def test_the_supervisor_fails_safe_on_a_controller_fault():
    f = FakeFlight()
    to_offboard(f)
    assert f.step().action == Action.control
    d = f.step(controller_fault="gain k_x left (0, inf): -0.01 at t = 3.000000 s")
    assert (d.action, d.handback, d.exit_code) == (Action.hand_back, "hold", 1)
    assert d.status == "diverged: gain k_x left (0, inf): -0.01 at t = 3.000000 s"
    assert flight_exit_code(d.status) == FAILED
