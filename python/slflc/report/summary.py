"""DIR/summary.json: one object per study, merged as studies finish; the machine it ran on."""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path
from slflc.core.storage import write_text


def save_summary(out_dir: str | Path, sections: dict) -> Path:
    """Merge ``sections`` (name -> value) into DIR/summary.json (creating it), in one write."""
    path = Path(out_dir) / "summary.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    data = json.loads(path.read_text()) if path.exists() else {}
    data.update(sections)
    write_text(path, json.dumps(data, indent=2))
    return path


def machine() -> str:
    """The processor, its cores and the Python that a report's timings were measured on."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"
