"""Every command on bad input: one line that names the file, field or option, exit code 2, and
never a traceback (the cases an outside pass found, and their kin)."""

import os
import subprocess
import sys

import pytest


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
    yield tmp_path
    locked.chmod(0o700)


def cases(d):
    f, locked = d / "a_file", d / "locked"
    return {
        "simulate --out under a file": (["simulate", "--time", "1", "--out", str(f / "x")], "--out"),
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
        "learning rate beyond the core's range": (
            ["simulate", str(d / "rates.toml"), "--time", "1", "--out", str(d / "o")], "alpha1"),
    } | ({} if os.geteuid() == 0 else {
        "simulate --out unwritable": (["simulate", "--time", "1", "--out", str(locked / "x")], "--out"),
    })


@pytest.mark.parametrize("name", list(cases(__import__("pathlib").Path("/d"))))
def test_bad_input_is_one_line_and_exit_code_2(files, name):
    args, needle = cases(files)[name]
    result = run(*args)
    assert result.returncode == 2, (result.returncode, result.stdout, result.stderr)
    assert "Traceback" not in result.stderr + result.stdout
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    # our own errors are one line; click's option errors add its usage lines before theirs
    assert lines[-1].lower().startswith("error: ") and needle in lines[-1], lines
    assert len(lines) == 1 or lines[0].startswith("Usage:"), lines


def test_an_internal_error_is_reported_as_such(monkeypatch):
    """A bug (here a forced TypeError inside a command) is not dressed up as bad input."""
    from click.testing import CliRunner

    from slflc import cli, runs

    monkeypatch.setattr(runs, "simulate_to", lambda *a, **k: (_ for _ in ()).throw(TypeError("boom")))
    result = CliRunner().invoke(cli.main, ["simulate", "--time", "1", "--out", "/tmp/slflc-int"])
    assert result.exit_code == 1
    assert "internal error: TypeError: boom" in result.output
