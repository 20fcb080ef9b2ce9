"""Airframe presets in scenarios and on the command line, and `slflc sitl` flying them over
MAVLink as pymavlink (a client nobody here wrote) sees them."""

import json
import subprocess
import sys
import time

import pytest
from pymavlink import mavutil

from slflc import _core
from slflc.scenario import configuration
from slflc.scenario.overrides import with_overrides
from slflc.scenario.schema import ScenarioError
from slflc.scenario.files import parse_scenario
from slflc.paper import case_studies

from loopback import free_port, slflc, start_pair

MAV_TYPES = {"tricopter": mavutil.mavlink.MAV_TYPE_TRICOPTER,
             "quad_x": mavutil.mavlink.MAV_TYPE_QUADROTOR,
             "hex_x": mavutil.mavlink.MAV_TYPE_HEXAROTOR}


def test_every_airframe_has_its_mavlink_type():
    assert {a: info["mav_type"] for a, info in _core.airframes.items()} == MAV_TYPES


def test_a_preset_fills_the_keys_a_scenario_leaves_out():
    quad = parse_scenario({"vehicle": {"airframe": "quad_x", "mass": 1.875}})
    assert quad.vehicle.mass == 1.875  # given: kept
    assert quad.vehicle.inertia == pytest.approx((0.0216667, 0.0216667, 0.04), rel=1e-4)  # X500
    assert quad.vehicle.rotor_speed_max == pytest.approx(1000 / (2 * 3.141592653589793))
    assert parse_scenario({}).vehicle.airframe == "tricopter"
    cfg = configuration.flight_config(quad, "flc")
    assert cfg.vehicle.airframe == _core.Airframe.quad_x


def test_an_unknown_airframe_is_one_line_naming_the_key():
    with pytest.raises(ScenarioError, match=r"vehicle\.airframe.*quad_x") as e:
        parse_scenario({"vehicle": {"airframe": "octo"}}, "s.toml")
    assert "\n" not in str(e.value)


def test_changing_the_airframe_keeps_what_the_scenario_chose():
    case = case_studies.load_case("case_I")
    hex_ = with_overrides(case, "case_I", airframe="hex_x")
    assert hex_.vehicle.airframe == "hex_x"
    assert hex_.vehicle.mass == case.vehicle.mass == 1.875   # the case's take-off mass
    assert hex_.vehicle.empty_mass == case.vehicle.empty_mass
    assert hex_.vehicle.thrust_model_error == case.vehicle.thrust_model_error
    assert hex_.vehicle.inertia == pytest.approx((0.011, 0.015, 0.021))  # the Typhoon's
    assert with_overrides(hex_, "h", airframe="tricopter").vehicle.inertia == case.vehicle.inertia


@pytest.mark.slow
def test_simulate_flies_an_airframe_from_the_command_line(tmp_path):
    out = subprocess.run([sys.executable, "-m", "slflc.cli", "simulate", "--airframe", "hex_x",
                          "--duration", "5", "--controller", "sl_flc", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "hex_x" in out.stdout
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["controllers"]["sl_flc"]["exit_status"].startswith("completed")
    bad = subprocess.run([sys.executable, "-m", "slflc.cli", "simulate", "--airframe", "octo"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr


@pytest.mark.parametrize("airframe", list(MAV_TYPES))
def test_sitl_reports_the_airframes_mav_type(airframe, processes):  # noqa: F811
    port = free_port()
    client = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}")
    try:
        sitl = slflc("sitl", "--airframe", airframe, "--connection", f"udpout:127.0.0.1:{port}",
                     "--duration", "20")
        processes.append(sitl)
        deadline = time.monotonic() + 20
        heartbeat = None
        while heartbeat is None and time.monotonic() < deadline:
            heartbeat = client.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
        assert heartbeat is not None, "no HEARTBEAT from slflc sitl"
        assert heartbeat.type == MAV_TYPES[airframe]
    finally:
        client.close()


def test_fly_flies_a_quadrotor_through_sitl(tmp_path, processes):  # noqa: F811
    scenario = tmp_path / "quad.toml"
    scenario.write_text('name = "quad"\nduration = 4.0\n[vehicle]\nairframe = "quad_x"\n'
                        '[trajectory]\nkind = "hover"\ncenter = [0.0, 0.0, 1.5]\n')
    _, fly, _ = start_pair(processes, str(scenario), tmp_path / "quad.csv", ("--lockstep",),
                           ("--clock", "vehicle", "--controller", "sl_flc"))
    out, _ = fly.communicate(timeout=90)
    assert fly.returncode == 0, out
    assert "completed" in out
