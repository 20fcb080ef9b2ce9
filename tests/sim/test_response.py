"""Response and ResponseSet: checked shapes, named signals with units, tables."""

import numpy as np
import pytest

from slflc.sim import flight
from slflc.sim.response import Response, ResponseSet
from slflc.scenario.schema import Scenario


def tiny(**overrides):
    n = 4
    values = dict(label="t", time=np.arange(n) * 0.1, states=np.zeros((2, n)), state_names=("a", "b"),
                  inputs=np.ones(n), input_names=("u",), gains=np.zeros((1, n)), gain_names=("k",),
                  disturbance_estimate=np.zeros(n), disturbance_names=("d",))
    values.update(overrides)
    return Response(**values)


def test_a_block_whose_shape_does_not_match_its_names_is_refused():
    with pytest.raises(ValueError, match=r"states: must have shape \(2, 4\)"):
        tiny(states=np.zeros((3, 4)))
    with pytest.raises(ValueError, match=r"inputs: must have shape \(1, 4\)"):
        tiny(inputs=np.zeros(5))
    with pytest.raises(ValueError, match=r"signals\['s'\]"):
        tiny(signals={"s": np.zeros(3)})
    with pytest.raises(ValueError, match="status: must be one of"):
        tiny(status="fine")


def test_signals_are_found_by_name_across_blocks():
    r = tiny(signals={"s": np.arange(4.0)})
    assert r.signal("u").tolist() == [1.0] * 4
    assert r.signal("s").tolist() == [0.0, 1.0, 2.0, 3.0]
    with pytest.raises(KeyError, match="no such signal; signals: a, b, u, k, d, s"):
        r.signal("nope")
    assert list(r.to_pandas().columns) == ["time", "a", "b", "u", "k", "d", "s"]


def test_a_simulated_response_carries_the_record_with_units_and_its_status():
    r = flight.simulate(Scenario(duration=1.0), "sl_flc")
    assert r.status == "completed" and r.completed
    assert r.reference_names == ("x_ref", "y_ref", "z_ref")
    assert r.label_of("thrust_cmd") == "thrust_cmd (N)"
    assert {"tilt_cmd", "tilt_limited", "thrust_limited"} <= set(r.signals)
    assert r.info["rejected_estimates"] == 0


def test_a_crash_is_a_status_not_a_sentence_to_parse():
    weak = Scenario(duration=3.0, vehicle={"rotor_speed_max": 60.0})  # cannot lift itself
    r = flight.simulate(weak, "flc")
    assert r.status == "crashed" and not r.completed
    assert r.exit_status.startswith("crashed")


def test_a_response_set_stacks_its_laws():
    responses = flight.simulate_all(Scenario(duration=0.5, controllers=["flc", "sl_flc"]))
    assert isinstance(responses, ResponseSet) and list(responses) == ["flc", "sl_flc"]
    frame = responses.to_pandas()
    assert set(frame["controller"]) == {"flc", "sl_flc"}
    assert len(frame) == sum(r.time.size for r in responses.values())
