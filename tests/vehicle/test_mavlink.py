"""The MAVLink runtime against the MAVLink simulator, both as separate processes on loopback."""

import math
import os
import re
import signal
import socket
import time

import numpy as np
import pytest

from slflc.sim import flight
from slflc.vehicle import fault_injection
from slflc.vehicle import flight_log
from slflc.vehicle import frames
from slflc.vehicle import modes
from slflc.vehicle.link import MAV, Link
from slflc.paper import case_studies as experiments

from loopback import check_failsafe, free_port, hover_scenario, slflc, start_pair

CASE_I = str(experiments.scenario_path("case_I"))


def wait_for_offboard(log, seconds, timeout=20.0):
    """Wait until the log shows `seconds` of offboard control."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if log.exists():
            try:
                frame = flight_log.read_log(log)
            except Exception:
                frame = None
            if frame is not None:
                active = frame[frame["phase"] == "offboard"]
                if len(active) and active["time"].max() >= seconds:
                    return
        time.sleep(0.05)
    raise AssertionError("the runtime never flew under offboard control")


def test_case_I_through_mavlink_tracks_the_in_process_flight(tmp_path, processes):
    log = tmp_path / "case_I.csv"
    _, fly, _ = start_pair(processes, CASE_I, log, ("--lockstep", "--duration", "90"),
                           ("--clock", "vehicle", "--controller", "sl_flc"))
    out, _ = fly.communicate(timeout=120)
    assert fly.returncode == 0, out
    assert "completed" in out
    frame = flight_log.read_log(log)
    remote = flight_log.response_from_log(frame)
    local = flight.simulate(experiments.load_case("case_I"), "sl_flc")
    # the same flight in-process and over MAVLink: paths within 3 cm on average, errors within 25 %
    t = local.time[local.time < remote.time[-1]]
    distance = np.sqrt(sum((np.interp(t, remote.time, remote.state(a)) - local.state(a)[: len(t)]) ** 2
                           for a in ("x", "y", "z")))
    assert distance.mean() < 0.03
    m_remote, m_local = flight.metrics(remote), flight.metrics(local)
    for key in ("mean_euclidean_error_m", "mean_abs_z_error_m"):
        assert m_remote[key] == pytest.approx(m_local[key], rel=0.25)
    assert remote.time[-1] > 70.0  # the whole 71 s trajectory was flown
    assert np.ptp(remote.disturbance_estimate[2]) > 0.3  # and d_hat_w learnt the drops


def test_cutting_the_link_triggers_the_failsafe_within_a_quarter_second(tmp_path, processes):
    log = tmp_path / "cut.csv"
    sitl, fly, _ = start_pair(processes, hover_scenario(tmp_path), log)
    wait_for_offboard(log, 1.0)
    os.kill(sitl.pid, signal.SIGSTOP)  # the link goes silent
    check_failsafe(fly, log, time.time())


def test_garbage_and_foreign_systems_are_ignored(tmp_path, processes):
    log = tmp_path / "noise.csv"
    _, fly, port = start_pair(processes, hover_scenario(tmp_path, duration=6.0), log)
    wait_for_offboard(log, 0.5)
    intruder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    mav = MAV.MAVLink(None, srcSystem=42, srcComponent=1)
    rng = np.random.default_rng(1)
    for i in range(300):
        intruder.sendto(rng.bytes(int(rng.integers(1, 300))), ("127.0.0.1", port))
        intruder.sendto(mav.local_position_ned_encode(0, 50.0, 50.0, -50.0, 0, 0, 0).pack(mav),
                        ("127.0.0.1", port))
        time.sleep(0.005)
    intruder.close()
    out, _ = fly.communicate(timeout=30)
    assert fly.returncode == 0, out
    assert "completed" in out
    foreign = counter(out, "link_foreign_address")
    assert foreign >= 600
    frame = flight_log.read_log(log)
    active = frame[frame["phase"] == "offboard"]
    assert active["z"].between(1.4, 1.6).all()  # never took the intruder's position


def test_the_parser_survives_any_bytes():
    link = Link("udpin:127.0.0.1:0", 245, 191, peer_system=1)
    rng = np.random.default_rng(7)
    mav = MAV.MAVLink(None, srcSystem=1, srcComponent=1)
    good = mav.heartbeat_encode(MAV.MAV_TYPE_TRICOPTER, MAV.MAV_AUTOPILOT_PX4, 1, 0, 4).pack(mav)
    recovered = 0
    for _ in range(500):
        link._parse(rng.bytes(int(rng.integers(0, 400))))  # never raises
        # each datagram is parsed on its own: garbage never swallows the next valid one
        if link._parse(good):
            recovered += 1
    assert recovered == 500
    assert link.counters.bad_data > 0
    link.close()


def test_log_reads_back_after_kill_9(tmp_path, processes):
    log = tmp_path / "killed.csv"
    _, fly, _ = start_pair(processes, hover_scenario(tmp_path), log)
    wait_for_offboard(log, 1.0)
    time.sleep(0.37)
    os.kill(fly.pid, signal.SIGKILL)
    killed = time.time()
    fly.wait(timeout=5)
    frame = flight_log.read_log(log)
    assert killed - frame["wall_time"].iloc[-1] < 0.1
    assert (frame["phase"] == "offboard").sum() > 100


def test_ardupilot_without_thrust_option_is_refused(tmp_path, processes):
    _, fly, _ = start_pair(processes, hover_scenario(tmp_path, duration=3.0), tmp_path / "a.csv",
                           ("--autopilot", "ardupilot", "--guid-options", "0"))
    out, _ = fly.communicate(timeout=30)
    assert fly.returncode == 2, out
    assert "GUID_OPTIONS" in out and "bit 3" in out


def test_ardupilot_with_thrust_option_flies_guided_nogps(tmp_path, processes):
    log = tmp_path / "ap.csv"
    _, fly, _ = start_pair(processes, hover_scenario(tmp_path, duration=3.0), log,
                           ("--autopilot", "ardupilot", "--lockstep"), ("--clock", "vehicle"))
    out, _ = fly.communicate(timeout=60)
    assert fly.returncode == 0, out
    assert "guided_nogps: flying" in out
    frame = flight_log.read_log(log)
    assert (frame["mode"] == "guided_nogps").sum() > 250


def test_an_external_motion_capture_stream_replaces_the_autopilot_estimate(tmp_path, processes):
    log, mocap_port = tmp_path / "mocap.csv", free_port()
    _, fly, _ = start_pair(processes, hover_scenario(tmp_path, duration=5.0), log,
                           ("--lockstep", "--mocap", f"udpout:127.0.0.1:{mocap_port}"),
                           ("--clock", "vehicle", "--mocap", f"udpin:127.0.0.1:{mocap_port}"))
    out, _ = fly.communicate(timeout=60)
    assert fly.returncode == 0, out
    frame = flight_log.read_log(log)
    active = frame[frame["phase"] == "offboard"]
    assert len(active) > 400
    assert flight.metrics(flight_log.response_from_log(frame))["mean_euclidean_error_m"] < 0.03


def test_sigterm_hands_control_back_before_exiting(tmp_path, processes):
    log = tmp_path / "term.csv"
    sitl, fly, _ = start_pair(processes, hover_scenario(tmp_path), log)
    wait_for_offboard(log, 1.0)
    fly.send_signal(signal.SIGTERM)
    out, _ = fly.communicate(timeout=10)
    assert fly.returncode == 0, out
    assert "interrupted by SIGTERM: asking the autopilot to hold" in out
    frame = flight_log.read_log(log)
    assert frame["phase"].iloc[-1] == "handback_hold"
    sitl.terminate()  # the simulator prints its mode changes on the way out
    sitl_out, _ = sitl.communicate(timeout=10)
    assert "mode offboard -> loiter" in sitl_out


def test_faulty_estimates_are_rejected_and_counted_in_flight(tmp_path, processes):
    path = tmp_path / "faults.toml"
    path.write_text('duration = 5.0\n[trajectory]\nkind = "hover"\n[sensors]\nfault_probability = 0.02\n')
    log = tmp_path / "faults.csv"
    _, fly, _ = start_pair(processes, str(path), log, ("--lockstep",), ("--clock", "vehicle"))
    out, _ = fly.communicate(timeout=60)
    assert fly.returncode == 0, out
    frame = flight_log.read_log(log)
    assert frame["rejected"].max() > 0
    active = frame[frame["phase"] == "offboard"]
    assert np.isfinite(active[["roll_cmd", "pitch_cmd", "thrust_cmd"]].to_numpy()).all()


def test_implausible_estimates_are_rejected(tmp_path):
    from slflc.vehicle.runtime import OffboardRuntime, RuntimeOptions
    from slflc.scenario.schema import Scenario

    rt = OffboardRuntime(Scenario(), RuntimeOptions(connection="udpin:127.0.0.1:0",
                                                    log_path=str(tmp_path / "x.csv"), quiet=True))
    try:
        assert rt.accept((0.0, 0.0, 1.5), (0.0, 0.0, 0.0), 0)
        assert not rt.accept((math.nan, 0.0, 1.5), (0.0, 0.0, 0.0), 10)
        assert not rt.accept((0.0, 0.0, 1.5), (math.inf, 0.0, 0.0), 20)
        assert not rt.accept((0.0, 0.0, 1.5), (30.0, 0.0, 0.0), 30)  # faster than max_speed
        assert not rt.accept((40.0, 0.0, 1.5), (0.0, 0.0, 0.0), 40)  # a 40 m jump in 10 ms
        assert rt.accept((0.01, 0.0, 1.5), (0.1, 0.0, 0.0), 50)
        assert rt.estimate.rejected == 4
        assert rt.estimate.position == (0.01, 0.0, 1.5)
    finally:
        rt.log.close()
        rt.link.close()


def test_frames_round_trip():
    q = frames.quaternion_from_euler(0.1, -0.2, 0.3)
    assert frames.euler_from_quaternion(q) == pytest.approx((0.1, -0.2, 0.3))
    # positive core pitch (nose down, +x) is negative NED pitch
    assert frames.attitude_core_to_ned(0.1, 0.2, 0.3) == (0.1, -0.2, -0.3)
    assert frames.ned_to_core((1.0, 2.0, -1.5)) == (1.0, -2.0, 1.5)
    assert frames.normalised_thrust(1.875 * 9.81, 1.875, 9.81, 0.5) == pytest.approx(0.5)
    assert frames.normalised_thrust(1e9, 1.875, 9.81, 0.5) == 1.0
    assert modes.mode_name(modes.PX4, modes.px4_custom_mode("offboard")) == "offboard"
    assert modes.mode_name(modes.PX4, modes.px4_custom_mode("loiter")) == "loiter"


def counter(out: str, name: str) -> int:
    """A counter from the runtime's closing 'counters:' line."""
    return int(re.search(rf"\b{name} (\d+)", out.split("counters:")[-1]).group(1))


def read_until(process, pattern, timeout=20.0):
    """Lines of a process's output up to the first that contains `pattern`."""
    lines, deadline = [], time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if not line:
            break
        lines.append(line)
        if pattern in line:
            return lines
    raise AssertionError(f"{pattern!r} never appeared in: {''.join(lines)}")


@pytest.mark.skipif(not fault_injection.raw_sockets_available(),
                    reason="needs root for a raw socket (CI runs as root)")
@pytest.mark.parametrize("kind", ["garbage", "foreign"])
def test_a_flood_from_the_autopilots_own_address_never_stalls_the_loop(tmp_path, processes, kind):
    log = tmp_path / "flood.csv"
    sitl, fly, port = start_pair(processes, hover_scenario(tmp_path, duration=6.0), log)
    connected = read_until(fly, "connected to PX4")[-1]
    autopilot = ("127.0.0.1", int(connected.rsplit(":", 1)[1].split(",")[0]))
    wait_for_offboard(log, 0.5)
    sent = fault_injection.flood(autopilot, ("127.0.0.1", port), 50_000, 3.0, kind)
    out, _ = fly.communicate(timeout=30)
    assert sent > 60_000, f"the flood reached only {sent / 3.0:.0f} datagrams/s"
    frame = flight_log.read_log(log)
    active = frame[frame["phase"] == "offboard"]
    dropped = counter(out, "link_bad_data") + counter(out, "link_foreign_system")
    # the loop kept its rate while flooded (a stall of the old loop lasted 718 ms)
    period = active["loop_period"]
    assert period.quantile(0.99) < 0.015 and period.max() < 0.1, period.describe()
    if fly.returncode == 0:
        assert "completed" in out
        assert dropped > 10_000, out  # the flood reached the runtime for its 3 s
        assert active["z"].between(1.4, 1.6).all()
    else:  # estimates drowned in the flood: the failsafe fired, on time
        assert fly.returncode == 1 and "failsafe: no fresh estimate" in out, out
        assert dropped > 1_000, out
        assert frame["estimate_age"].iloc[-1] < 0.25
    assert np.degrees(active["tilt_cmd"].max()) < 10.0  # never pinned at the tilt limit
    assert sitl.poll() is None  # the vehicle never crashed


def test_an_impostor_that_speaks_first_is_ignored(tmp_path, processes):
    """Before the autopilot appears, an impostor on another port claims system 1 with positions
    and a ground station's heartbeat; the runtime waits for a real autopilot heartbeat."""
    log, port = tmp_path / "impostor.csv", free_port()
    scenario = hover_scenario(tmp_path, duration=3.0)
    fly = slflc("fly", scenario, "--connection", f"udpin:127.0.0.1:{port}", "--log", str(log),
                "--clock", "vehicle")
    processes.append(fly)
    read_until(fly, "waiting for an autopilot heartbeat")
    impostor = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    mav = MAV.MAVLink(None, srcSystem=1, srcComponent=1)
    for i in range(50):
        impostor.sendto(mav.local_position_ned_encode(i, 9.0, 9.0, -4.0, 0, 0, 0).pack(mav),
                        ("127.0.0.1", port))
        impostor.sendto(mav.heartbeat_encode(MAV.MAV_TYPE_GCS, MAV.MAV_AUTOPILOT_INVALID, 0, 0, 4)
                        .pack(mav), ("127.0.0.1", port))
        time.sleep(0.005)
    sitl = slflc("sitl", scenario, "--connection", f"udpout:127.0.0.1:{port}", "--lockstep")
    processes.append(sitl)
    for i in range(100):  # and keeps talking while the real autopilot flies
        impostor.sendto(mav.local_position_ned_encode(i, 9.0, 9.0, -4.0, 0, 0, 0).pack(mav),
                        ("127.0.0.1", port))
        time.sleep(0.01)
    impostor.close()
    out, _ = fly.communicate(timeout=60)
    assert fly.returncode == 0, out
    counted = {name: counter(out, f"link_{name}") for name in ("before_peer", "foreign_address")}
    # of the 200 impostor frames: those before the autopilot appeared, then those after the lock
    assert counted["before_peer"] >= 90 and sum(counted.values()) >= 140, counted
    frame = flight_log.read_log(log)
    assert frame["z"].dropna().between(1.4, 1.6).all()  # never the impostor's 4 m


def test_signed_links_ignore_an_unsigned_autopilot(tmp_path, processes):
    key = tmp_path / "key"
    key.write_text("ab" * 32)
    scenario = hover_scenario(tmp_path, duration=2.0)
    # both signed: the flight completes
    _, fly, _ = start_pair(processes, scenario, tmp_path / "signed.csv",
                           ("--lockstep", "--signing-key", str(key)),
                           ("--clock", "vehicle", "--signing-key", str(key)))
    out, _ = fly.communicate(timeout=60)
    assert fly.returncode == 0 and "completed" in out, out
    # an autopilot without the key is never accepted
    _, fly, _ = start_pair(processes, scenario, tmp_path / "unsigned.csv", ("--lockstep",),
                           ("--clock", "vehicle", "--signing-key", str(key)))
    out, _ = fly.communicate(timeout=60)
    assert fly.returncode == 2 and "no autopilot heartbeat" in out, out
    assert counter(out, "link_bad_signature") > 0  # refused as unsigned, not as garbage
    assert counter(out, "link_bad_data") == 0


def real_time_flight(tmp_path, processes, scenario, name):
    log = tmp_path / f"{name}.csv"
    _, fly, _ = start_pair(processes, scenario, log)
    out, _ = fly.communicate(timeout=40)
    assert fly.returncode == 0, out
    frame = flight_log.read_log(log)
    active = frame[frame["phase"] == "offboard"]
    worst = active["tilt_cmd"].idxmax()
    return active, {"max_tilt_deg": float(np.degrees(active["tilt_cmd"].max())),
                    "at_s": float(active["time"][worst]), "held": counter(out, "loop_held"),
                    "skipped": counter(out, "loop_skipped"),
                    "max_period_ms": float(1000 * active["loop_period"].max())}


def test_real_time_flight_steps_the_core_with_the_estimates_spacing_never_the_wall_gap(
        tmp_path, processes):
    """The fix itself, independent of how busy the host is: every controller dt is a whole
    number of the simulator's 10 ms estimate periods, whatever the cycle's wall-clock period."""
    active, summary = real_time_flight(tmp_path, processes, hover_scenario(tmp_path, 4.0), "dt")
    dt = active["controller_dt"].dropna().to_numpy()
    assert len(dt) > 350, summary
    assert np.abs(dt / 0.01 - np.round(dt / 0.01)).max() < 1e-6
    assert np.abs(active["loop_period"] - 0.01).max() > 1e-5  # the wall periods did vary


def cpu_bound():  # a process that keeps one core busy
    while True:
        pass


def test_real_time_commanded_tilt_stays_near_the_in_process_flight(tmp_path, processes):
    """With two CPU-bound processes beside it on this (2-core) host, the real-time flight's
    largest commanded tilt stays within 1.5 times the in-process flight's: a late cycle delays
    commands, never changes them (before, one 16.9 ms cycle commanded 35 deg against 6.4)."""
    import multiprocessing

    path = tmp_path / "eight.toml"
    path.write_text('name = "eight"\nduration = 8.0\n[trajectory]\nkind = "figure_eight"\n')
    from slflc.scenario.files import load_scenario

    local = flight.simulate(load_scenario(path), "sl_flc")
    roll, pitch = local.inputs[0], local.inputs[1]
    in_process = np.degrees(np.arccos(np.cos(roll) * np.cos(pitch)).max())
    busy = [multiprocessing.Process(target=cpu_bound, daemon=True) for _ in range(2)]
    for p in busy:
        p.start()
    try:
        _, result = real_time_flight(tmp_path, processes, str(path), "eight")
    finally:
        for p in busy:
            p.terminate()
    assert result["max_tilt_deg"] <= 1.5 * in_process, (in_process, result)


def test_sitl_repositions_to_a_global_target_and_holds_there():
    """MAV_CMD_DO_REPOSITION as COMMAND_INT (how ground stations send 'go to'), handled in-process."""
    from slflc.vehicle.sitl import EARTH_RADIUS, ORIGIN, SimulatedAutopilot, SitlOptions
    from slflc.scenario.files import parse_scenario

    scenario = parse_scenario({"trajectory": {"kind": "hover", "center": [0.0, 0.0, 1.5]}})
    sim = SimulatedAutopilot(scenario, SitlOptions(connection=f"udpout:127.0.0.1:{free_port()}"))
    try:
        gcs = MAV.MAVLink(None, srcSystem=255, srcComponent=190)
        north = np.degrees(4.0 / EARTH_RADIUS)  # 4 m north, 1 m higher
        command = gcs.command_int_encode(1, 1, MAV.MAV_FRAME_GLOBAL, MAV.MAV_CMD_DO_REPOSITION, 0, 0,
                                         -1, 0, 0, math.nan, int(round((ORIGIN[0] + north) * 1e7)),
                                         int(round(ORIGIN[1] * 1e7)), ORIGIN[2] + 2.5)
        sim.handle(gcs.decode(bytearray(command.pack(gcs))))
        assert sim.mode == "loiter"
        for _ in range(1200):  # 12 s
            assert sim.advance()
        x, y, z = sim.vehicle.position
        assert (x, y, z) == pytest.approx((4.0, 0.0, 2.5), abs=0.05)
    finally:
        sim.link.close()
