"""The runtime ends a flight whose laws can no longer fly (a learnt gain outside (0, inf), as the
core's position controller reports it) through its supervisor: the failsafe, exit code 1."""

import time

import pytest

from slflc.scenario.schema import Scenario
from slflc.sim.status import FAILED, flight_exit_code
from slflc.vehicle import modes
from slflc.vehicle.runtime import EstimateSample, OffboardRuntime, RuntimeOptions, _ControlledFlight
from slflc.vehicle.supervisor import Action, Phase


@pytest.fixture
def runtime(tmp_path):
    # SL-FLC learning k1 fast (alpha1 = 1 /s^2 per unit of c e1) and without a dead zone
    scenario = Scenario(controller={"position_learning_rates": [1.0, 1.0, 1.0],
                                    "dead_zone_position": [0.0, 0.0, 0.0],
                                    "dead_zone_velocity": [0.0, 0.0, 0.0]})
    rt = OffboardRuntime(scenario, RuntimeOptions(connection="udpin:127.0.0.1:0", law="sl_flc",
                                                  log_path=str(tmp_path / "x.csv"), quiet=True))
    yield rt
    rt.log.close()
    rt.link.close()


def test_the_runtime_ends_the_flight_when_a_learnt_gain_turns_negative(runtime):
    rt = runtime
    flight_state = _ControlledFlight(rt)
    rt.autopilot, rt.mode = modes.PX4, modes.offboard_mode(modes.PX4)
    center = (0.0, 0.0, 1.5)

    def cycle(position, velocity, stamp):
        now = time.monotonic()
        rt.estimate.position, rt.estimate.velocity = position, velocity
        rt.estimate.attitude, rt.estimate.stamp, rt.estimate.received = (0.0, 0.0, 0.0), stamp, now
        # the estimate as accepted (the jump below is past the plausibility check, on purpose)
        rt.pending.append(EstimateSample(position, velocity, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), stamp))
        rt.last_autopilot_message = now
        decision = rt.step_supervisor(now, flight_state)
        flight_state.act(decision, now, rt.period)
        return decision

    assert cycle(center, (0.0, 0.0, 0.0), 1.0).action == Action.stream_neutral
    d = cycle(center, (0.0, 0.0, 0.0), 1.01)  # the pilot is in offboard: control from here
    assert d.entered_offboard and rt.supervisor.phase == Phase.offboard
    # 1 m behind the reference and a 10 m/s jump: eq. 17 drives k_x through zero in one step
    d = cycle((center[0] - 1.0, 0.0, 1.5), (10.0, 0.0, 0.0), 1.02)
    assert d.action == Action.control and rt.controller.gains[0] <= 0
    assert flight_state.fault.startswith("gain k_x left (0, inf)")
    d = cycle((center[0] - 1.0, 0.0, 1.5), (10.0, 0.0, 0.0), 1.03)
    assert (d.action, d.handback, d.exit_code) == (Action.hand_back, "hold", 1)
    assert d.status.startswith("diverged: gain k_x left (0, inf)") and " at t = " in d.status
    assert rt.finish(d).exit_code == FAILED
