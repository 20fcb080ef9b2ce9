"""Helpers of the tests that fly `slflc sitl` and `slflc fly` as processes on loopback (the
fixture that stops them, ``processes``, is in conftest.py)."""

import socket
import subprocess
import sys
import time


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    """A port on 127.0.0.1 that nothing holds now: UDP, or TCP with ``socket.SOCK_STREAM``."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def ends_with_the_tests() -> None:
    """For ``preexec_fn``: the child gets SIGTERM when the test process dies (Linux's
    PR_SET_PDEATHSIG), so a test killed by a timeout leaves no simulator running."""
    import ctypes
    import signal

    try:
        ctypes.CDLL(None).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass


def slflc(*args, **kw) -> subprocess.Popen:
    """`python -m slflc.cli ARGS` as a process whose output (stdout and stderr) is a text pipe."""
    return subprocess.Popen([sys.executable, "-m", "slflc.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, preexec_fn=ends_with_the_tests, **kw)


def hover_scenario(tmp_path, duration=30.0):
    path = tmp_path / "hover.toml"
    path.write_text(f'name = "hover"\nduration = {duration}\n[trajectory]\nkind = "hover"\n'
                    'center = [0.0, 0.0, 1.5]\n')
    return str(path)


def start_pair(processes, scenario, log, sitl_args=(), fly_args=()):
    """Start `slflc sitl` and `slflc fly` on a fresh loopback port; returns (sitl, fly, port)."""
    port = free_port()
    sitl = slflc("sitl", scenario, "--connection", f"udpout:127.0.0.1:{port}", *sitl_args)
    processes.append(sitl)
    fly = slflc("fly", scenario, "--connection", f"udpin:127.0.0.1:{port}", "--log", str(log),
                *fly_args)
    processes.append(fly)
    return sitl, fly, port


def wait_for(condition, timeout=10.0, period=0.05):
    """The first true value of ``condition()`` within ``timeout`` s (polled every ``period``),
    else its last value."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(period)
    return condition()


def check_failsafe(fly, log, cut: float) -> None:
    """The runtime ``fly`` (a process) ended on the estimate failsafe within a quarter second of
    the estimate's cut at wall time ``cut``: exit 1, one hand-back row in its log ``log``, the
    estimate then at least 0.2 s old."""
    from slflc.vehicle import flight_log

    out, _ = fly.communicate(timeout=10)
    assert fly.returncode == 1, out
    assert "failsafe: no fresh estimate" in out, out
    frame = flight_log.read_log(log)
    handback = frame[frame["phase"].str.startswith("handback")]
    assert len(handback) == 1
    assert handback["wall_time"].iloc[0] - cut < 0.25
    assert handback["estimate_age"].iloc[0] >= 0.2
