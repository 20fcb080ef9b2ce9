"""The command line: reproduce writes the promised files, bench prints its figures."""

import json

import pytest
from click.testing import CliRunner

from slflc.cli import main


@pytest.mark.slow
def test_reproduce_second_order_writes_panels_data_and_summary(tmp_path):
    result = CliRunner().invoke(main, ["reproduce", "--only", "second-order", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "summary.json").read_text())["second_order"]
    assert summary["sl_flc"]["final_d_hat"] > 4.9
    figures = sorted(p.name for p in (tmp_path / "figures" / "second_order").glob("*.png"))
    assert len(figures) == 6
    assert (tmp_path / "data" / "second_order.parquet").stat().st_size > 0
    assert "SL-FLC" in result.output


@pytest.mark.slow
def test_bench_json_has_the_figures():
    result = CliRunner().invoke(main, ["bench", "--json", "--quick"])
    assert result.exit_code == 0, result.output
    figures = json.loads(result.output)
    for key in ("axis_step_ns", "python_step_us", "second_order_study_s"):
        assert figures[key] > 0
