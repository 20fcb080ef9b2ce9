"""The peers' benchmark: a peer that cannot run is one line saying why, never a traceback, and the
table of a run says it (no timing is asserted: speed lives in the bench)."""

from slflc.cli import bench


def test_a_peer_that_fails_is_a_skip_line():
    def missing():
        raise ModuleNotFoundError("No module named 'crazyflow'")

    assert bench._peer("crazyflow_1_worlds_drone_s_per_s", missing) == {
        "crazyflow_1_worlds_drone_s_per_s_skipped": "ModuleNotFoundError: No module named 'crazyflow'"}
    assert bench._peer("x", lambda a: a + 1, 1) == {"x": 2}


def test_the_table_names_each_figure_and_each_skip():
    table = bench.peers_table({
        "slflc_flight_realtime_factor": 4000.0, "slflc_batch_drone_s_per_s": 7000.0,
        "rotorpy_realtime_factor": 4.0,
        "crazyflow_1_worlds_drone_s_per_s_skipped": "ModuleNotFoundError: crazyflow",
        "batch_vs_single": 1.75, "load_average_before": 1.0, "load_average_after": 1.1,
        "machine": "test machine"})
    assert "| `slflc_flight_realtime_factor` | 4,000 |" in table
    assert "| `batch_vs_single` | 1.75 |" in table
    assert "skipped: ModuleNotFoundError: crazyflow" in table
    assert "load average 1.00 before, 1.10 after" in table
    assert "crazyflow_64" not in table  # not measured, not shown
