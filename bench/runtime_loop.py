"""The offboard runtime's loop timing in real time against `slflc sitl`, idle or under a flood of
datagrams spoofed from the autopilot's own address (needs root for the raw socket).

    python bench/runtime_loop.py --seconds 110 [--flood 50000]

Prints `slflc report`'s loop summary (period, jitter, overruns, skipped and held cycles, maximum
commanded tilt) and the runtime's counters.
"""

import argparse
import re
import socket
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

from slflc.vehicle import fault_injection


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=110.0)
    ap.add_argument("--flood", type=float, default=0.0, help="datagrams per second (0: none)")
    ap.add_argument("--kind", default="mixed", choices=["garbage", "foreign", "mixed"])
    a = ap.parse_args()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    tmp = Path(tempfile.mkdtemp())
    scenario = tmp / "hover.toml"
    scenario.write_text(f'name = "hover"\nduration = {a.seconds}\n[trajectory]\nkind = "hover"\n'
                        'center = [0.0, 0.0, 1.5]\n')
    run = [sys.executable, "-m", "slflc.cli"]
    sitl = subprocess.Popen(run + ["sitl", str(scenario), "--connection", f"udpout:127.0.0.1:{port}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    log = tmp / "flight.csv"
    fly = subprocess.Popen(run + ["fly", str(scenario), "--connection", f"udpin:127.0.0.1:{port}",
                                  "--log", str(log)], stdout=subprocess.PIPE, text=True)
    lines = []
    for line in fly.stdout:
        lines.append(line)
        found = re.search(r"at 127\.0\.0\.1:(\d+)", line)
        if found and a.flood > 0:
            source = ("127.0.0.1", int(found.group(1)))
            threading.Thread(target=fault_injection.flood, daemon=True,
                             args=(source, ("127.0.0.1", port), a.flood, a.seconds + 1.0, a.kind)).start()
    fly.wait()
    sitl.terminate()
    sitl.wait()
    print("".join(lines[-3:]), end="")
    subprocess.run(run + ["report", str(log), "--out", str(tmp / "report")], check=False)


if __name__ == "__main__":
    main()
