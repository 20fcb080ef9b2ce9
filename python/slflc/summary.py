"""DIR/summary.json: one object per study, merged as studies finish."""

from __future__ import annotations

import json
from pathlib import Path


def save_summary(out_dir: str | Path, section: str, value: dict) -> Path:
    """Merge ``section`` into DIR/summary.json (creating it)."""
    path = Path(out_dir) / "summary.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    data = json.loads(path.read_text()) if path.exists() else {}
    data[section] = value
    path.write_text(json.dumps(data, indent=2))
    return path
