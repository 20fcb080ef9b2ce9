"""Every command on bad input: one line that names the file, field or option, exit code 2, and
never a traceback (the cases an outside pass found, and their kin); a failed flight exits 1; a
bug is an internal error, exit code 1, never dressed up as bad input."""

import os
import subprocess
import sys

import pytest

from slflc.scenario.schema import LAWS


def run(*args, cwd=None, timeout=60):
    return subprocess.run([sys.executable, "-m", "slflc.cli", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=cwd)


@pytest.fixture
def files(tmp_path):
    (tmp_path / "a_file").write_text("x")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    renamed = tmp_path / "renamed.csv"
    renamed.write_text("wall_time,time,stage\n1,0,offboard\n")
    (tmp_path / "nested.toml").write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    (tmp_path / "utf16.toml").write_bytes('name = "x"\n'.encode("utf-16"))
    (tmp_path / "newline_key.toml").write_text('"bad\\nkey" = 1\n')
    (tmp_path / "binary.csv").write_bytes(b"\xff\xfe\x00garbage")
    (tmp_path / "rates.toml").write_text("[controller]\nposition_learning_rates = [1e308, 1e308, 1e308]\n")
    (tmp_path / "two_laws.toml").write_text('controllers = ["flc", "sl_flc"]\n')
    yield tmp_path
    locked.chmod(0o700)


def cases(d):
    f, locked = d / "a_file", d / "locked"
    return {
        "simulate --out under a file": (["simulate", "--duration", "1", "--out", str(f / "x")], "--out"),
        "reproduce --out under a file": (["reproduce", "--only", "second-order", "--out", str(f / "x")], "--out"),
        "report --out under a file": (["report", str(d / "renamed.csv"), "--out", str(f / "x")], "--out"),
        "report renamed columns": (["report", str(d / "renamed.csv"), "--out", str(d / "r")], "missing column"),
        "report binary file": (["report", str(d / "binary.csv"), "--out", str(d / "r")], "binary.csv"),
        "deeply nested TOML": (["simulate", str(d / "nested.toml"), "--out", str(d / "o")], "nested.toml"),
        "UTF-16 scenario": (["simulate", str(d / "utf16.toml"), "--out", str(d / "o")], "utf16.toml"),
        "TOML key with a newline": (["simulate", str(d / "newline_key.toml"), "--out", str(d / "o")], "newline_key.toml"),
        "missing scenario": (["simulate", str(d / "absent.toml"), "--out", str(d / "o")], "absent.toml"),
        "fly port above 65535": (["fly", "--connection", "udpin:127.0.0.1:70000", "--log", str(d / "l.csv")], "connection"),
        "fly unresolvable host": (["fly", "--connection", "udpin:no-such-host.invalid:14540", "--log", str(d / "l.csv")], "connection"),
        "fly address not on this machine": (["fly", "--connection", "udpin:192.0.2.1:14540", "--log", str(d / "l.csv")], "connection"),
        "fly missing serial device": (["fly", "--connection", "serial:/dev/no-such-tty:57600", "--log", str(d / "l.csv")], "serial"),
        "fly bad URL": (["fly", "--connection", "tcp:1.2.3.4:5", "--log", str(d / "l.csv")], "connection"),
        "fly --log unwritable": (["fly", "--log", str(f / "x.csv")], "--log"),
        "fly missing signing key": (["fly", "--signing-key", str(d / "nokey"), "--log", str(d / "l.csv")], "signing key"),
        "sitl port above 65535": (["sitl", "--connection", "udpout:127.0.0.1:99999"], "connection"),
        "sitl port 0": (["sitl", "--connection", "udpout:127.0.0.1:0"], "connection"),
        "sitl speed NaN": (["sitl", "--speed", "nan", "--duration", "1"], "--speed"),
        "sitl --ros2 with MAVLink's lockstep": (["sitl", "--ros2", "--lockstep"], "--lockstep"),
        "sitl --ros2 as ArduPilot": (["sitl", "--ros2", "--autopilot", "ardupilot"], "--autopilot"),
        "ros2 fly into an existing bag folder": (["ros2", "fly", "--bag", str(d), "--log", str(d / "l.csv")], "--bag"),
        "ros2 fly with a bag where no folder can be made": (["ros2", "fly", "--bag", "/proc/nope/bag", "--log", str(d / "l.csv")], "--bag"),
        "ros2 fly with a mocap type and no topic": (["ros2", "fly", "--mocap-type", "odometry", "--log", str(d / "l.csv")], "--mocap-type"),
        "ros2 fly with an empty mocap topic": (["ros2", "fly", "--mocap-topic", " ", "--log", str(d / "l.csv")], "--mocap-topic"),
        "report a folder that is no bag": (["report", str(locked), "--out", str(d / "r")], "locked"),
        "simulate --duration 0": (["simulate", "--duration", "0", "--out", str(d / "o")], "--duration"),
        "simulate --seed negative": (["simulate", "--seed", "-1", "--out", str(d / "o")], "--seed"),
        "fly a scenario with several controllers": (
            ["fly", str(d / "two_laws.toml"), "--log", str(d / "l.csv")], "controllers"),
        "learning rate beyond the core's range": (
            ["simulate", str(d / "rates.toml"), "--duration", "1", "--out", str(d / "o")], "controller.position_learning_rates"),
    } | ({} if os.geteuid() == 0 else {
        "simulate --out unwritable": (["simulate", "--duration", "1", "--out", str(locked / "x")], "--out"),
    })


#: the cases the inner loop runs (each is a process of its own, about a second); the rest are slow
QUICK = ("missing scenario", "fly bad URL", "sitl speed NaN")


@pytest.mark.parametrize("name", [n if n in QUICK else pytest.param(n, marks=pytest.mark.slow)
                                  for n in cases(__import__("pathlib").Path("/d"))])
def test_bad_input_is_one_line_and_exit_code_2(files, name):
    args, needle = cases(files)[name]
    result = run(*args)
    assert result.returncode == 2, (result.returncode, result.stdout, result.stderr)
    assert "Traceback" not in result.stderr + result.stdout
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    # our own errors are one line; click's option errors add its usage lines before theirs
    assert lines[-1].lower().startswith("error: ") and needle in lines[-1], lines
    assert len(lines) == 1, lines


def raise_(exc):
    def fail(*args, **kwargs):
        raise exc
    return fail


@pytest.mark.parametrize("exc, shown", [
    (TypeError("boom"), "TypeError: boom"),
    (ValueError("a plain bug"), "ValueError: a plain bug"),  # not "error: ..." with exit code 2
    (FileNotFoundError(2, "No such file or directory", "/nowhere/internal.bin"), "FileNotFoundError"),
])
def test_an_internal_error_is_reported_as_such(monkeypatch, tmp_path, exc, shown):
    """A bug (here forced inside a command), a ValueError or an OSError about a path the user did
    not give included, is an internal error with exit code 1, not bad input."""
    from click.testing import CliRunner

    from slflc import cli as commands
    from slflc.report import runs

    monkeypatch.delenv("SLFLC_DEBUG", raising=False)
    monkeypatch.setattr(runs, "simulate_to", raise_(exc))
    result = CliRunner().invoke(commands.main, ["simulate", "--duration", "1", "--out", str(tmp_path)])
    assert result.exit_code == 1, result.output
    assert f"internal error: {shown}" in result.output
    assert "Traceback" not in result.output


def test_an_os_error_on_the_users_path_is_bad_input(monkeypatch, tmp_path):
    from click.testing import CliRunner

    from slflc import cli as commands
    from slflc.report import runs

    monkeypatch.setattr(runs, "simulate_to", raise_(
        OSError(28, "No space left on device", str(tmp_path / "o" / "flight.parquet"))))
    result = CliRunner().invoke(commands.main, ["simulate", "--out", str(tmp_path / "o")])
    assert result.exit_code == 2, result.output
    assert result.output.startswith("error: ") and "No space left on device" in result.output


def test_slflc_debug_shows_the_traceback_of_an_internal_error(monkeypatch, tmp_path):
    from click.testing import CliRunner

    from slflc import cli as commands
    from slflc.report import runs

    monkeypatch.setenv("SLFLC_DEBUG", "1")
    monkeypatch.setattr(runs, "simulate_to", raise_(ValueError("a plain bug")))
    result = CliRunner().invoke(commands.main, ["simulate", "--out", str(tmp_path)])
    assert result.exit_code == 1
    assert isinstance(result.exception, ValueError)  # raised on, for Python to print


# ---- a failed flight: exit code 1 -----------------------------------------------------------

WEAK = 'name = "weak"\nduration = 5\ncontrollers = ["sl_flc"]\n[vehicle]\nrotor_speed_max = 25\n'


@pytest.mark.slow
def test_simulate_exits_1_when_the_vehicle_crashes(tmp_path):
    """Rotors that cannot lift the vehicle: it falls from 1.5 m and hits the ground in 0.6 s."""
    (tmp_path / "weak.toml").write_text(WEAK)
    result = run("simulate", str(tmp_path / "weak.toml"), "--out", str(tmp_path / "o"))
    assert result.returncode == 1, (result.stdout, result.stderr)
    assert "crashed: hit the ground" in result.stdout
    assert result.stderr.strip().splitlines()[-1].startswith("failed: sl_flc: crashed")
    assert (tmp_path / "o" / "summary.json").exists()  # the results are still written
    assert "Traceback" not in result.stderr


def test_sitl_exits_1_when_the_vehicle_crashes(tmp_path):
    """The same vehicle as a MAVLink autopilot: it falls onto the ground at 5 m/s, a crash and
    not a landing."""
    (tmp_path / "weak.toml").write_text(WEAK)
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    result = run("sitl", str(tmp_path / "weak.toml"), "--speed", "10", "--duration", "5",
                 "--connection", f"udpout:127.0.0.1:{port}")
    assert result.returncode == 1, (result.stdout, result.stderr)
    assert result.stdout.strip().splitlines()[-1].startswith("crashed: hit the ground")
    assert "landed" not in result.stdout


@pytest.mark.slow
def test_a_completed_flight_exits_0(tmp_path):
    result = run("simulate", "--controller", "flc", "--duration", "1", "--trajectory", "hover",
                 "--out", str(tmp_path / "o"))
    assert result.returncode == 0, (result.stdout, result.stderr)
    assert result.stderr == ""


@pytest.mark.parametrize("status, code", [
    ("completed: reached the end time", 0),
    ("completed: trajectory flown", 0),
    ("stopped by SIGINT at t = 3.00 s", 0),
    ("interrupted by SIGTERM", 0),
    ("pilot took control: mode is posctl", 0),
    ("crashed: hit the ground at t = 0.573333 s", 1),
    ("diverged: tilted past 80 deg at t = 2.000000 s", 1),
    ("failsafe: no fresh estimate for 0.2 s", 1),
    ("running", 1),  # not known to be a success
    ("invalid configuration: x.k1: must be in (0, 1e4]", 2),
    ("refused: GUID_OPTIONS: is 0", 2),
])
def test_a_flights_exit_status_gives_its_exit_code(status, code):
    from slflc.sim.status import flight_exit_code, flight_failed

    assert flight_exit_code(status) == code
    assert flight_failed(status) == (code == 1)


# ---- one convention across the commands -----------------------------------------------------

def test_simulate_time_still_works_as_a_hidden_deprecated_name_of_duration(tmp_path):
    from click.testing import CliRunner

    from slflc import cli as commands

    result = CliRunner().invoke(commands.main, ["simulate", "--controller", "flc", "--time", "0.5",
                                           "--trajectory", "hover", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "deprecated; use --duration" in result.output
    assert "0.5 s" in result.output  # the flight's length
    assert "--time" not in CliRunner().invoke(commands.main, ["simulate", "--help"]).output


def test_the_same_things_have_the_same_option_names_everywhere():
    from slflc import cli as commands
    from slflc.scenario import schema

    options = {name: {opt for p in command.params if not getattr(p, "hidden", False)
                      for opt in p.opts}
               for name, command in commands.main.commands.items()}
    wanted = {"--out": {"reproduce", "simulate", "report", "calibrate", "identify", "campaign", "tune",
                        "replay", "baselines"},
              "--duration": {"simulate", "sitl", "fly", "tune"},
              "--seed": {"simulate", "sitl"},
              "--controller": {"simulate", "fly", "identify", "tune", "baselines"},
              "--airframe": {"simulate", "sitl"},
              "--connection": {"sitl", "fly"},
              "--signing-key": {"sitl", "fly"},
              "--mocap": {"sitl", "fly"},
              "--hover-thrust": {"sitl", "fly"}}
    for option, names in wanted.items():
        assert {c for c, opts in options.items() if option in opts} == names, option
    assert not any("--time" in opts for opts in options.values())
    for command in ("simulate", "fly", "identify", "tune", "baselines"):
        (controller,) = [p for p in commands.main.commands[command].params if "--controller" in p.opts]
        assert tuple(controller.type.choices) == schema.LAWS


def test_fly_flies_one_law_by_a_documented_rule():
    from slflc.scenario.overrides import fly_law
    from slflc.core.errors import InputError
    from slflc.scenario.schema import Scenario
    from slflc.scenario.files import parse_scenario
    from slflc.paper import case_studies

    assert fly_law(Scenario(), None) == "sl_flc"  # no scenario: SL-FLC
    assert fly_law(parse_scenario({"duration": 5}), None) == "sl_flc"  # controllers not set
    assert fly_law(parse_scenario({"controllers": ["dob_flc"]}), None) == "dob_flc"
    assert fly_law(parse_scenario({"controllers": ["dob_flc"]}), "flc") == "flc"  # --controller wins
    case_I = case_studies.load_case("case_I")  # names every law
    assert fly_law(case_I, "sl_flc") == "sl_flc"
    with pytest.raises(InputError, match=rf"controllers: names {len(LAWS)} laws .* --controller"):
        fly_law(case_I, None, "case_I_mass.toml")
