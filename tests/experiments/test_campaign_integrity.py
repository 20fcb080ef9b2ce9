"""Campaign folders under faults: one writer a folder, one row a flight hash, write errors apart
from flight outcomes, full and read-only disks, torn part files, kills during writes."""

import os
import shutil
import subprocess
import sys
import textwrap
import time

import pytest

from slflc.experiments import campaign as campaigns

TINY = """
name = "tiny"
scenario = "case_III_wind.toml"
controllers = ["flc", "sl_flc"]
[set]
duration = 1.0
[factors.seed]
values = [1, 2, 3]
"""


def write(tmp_path, text=TINY, name="campaign.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def run_cli(*args, timeout=180):
    return subprocess.run([sys.executable, "-m", "slflc.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


def flights_once(out, expected):
    rows = campaigns.read_rows(out)
    assert len(rows) == expected and rows["hash"].is_unique
    return rows


def test_a_second_campaign_on_a_held_folder_is_one_line_and_exit_2(tmp_path):
    path = write(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    with campaigns.FolderLock(out):
        busy = run_cli("campaign", str(path), "--out", str(out), "--serial", "--no-progress")
    assert busy.returncode == 2
    assert busy.stderr.count("\n") == 1 and "Traceback" not in busy.stderr
    assert busy.stderr.startswith(f"error: {out}: another slflc campaign is writing this folder "
                                  f"(pid {os.getpid()} since ")
    assert campaigns.read_rows(out).empty
    done = run_cli("campaign", str(path), "--out", str(out), "--serial", "--no-progress")
    assert done.returncode == 0, done.stderr
    flights_once(out, 6)


def test_two_concurrent_campaigns_on_one_folder_fly_each_flight_once(tmp_path):
    path = write(tmp_path)
    out = tmp_path / "out"
    args = [sys.executable, "-m", "slflc.cli", "campaign", str(path), "--out", str(out),
            "--serial", "--no-progress"]
    procs = [subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    results = [(p.wait(timeout=180), p.stderr.read()) for p in procs]
    codes = sorted(code for code, _ in results)
    # one flew everything; the other found the folder held (exit 2) or, if it started after
    # the first ended, found every flight done (exit 0)
    assert codes in ([0, 0], [0, 2]), results
    for code, err in results:
        if code == 2:
            assert "another slflc campaign is writing this folder" in err
    flights_once(out, 6)


def test_the_reader_keeps_one_row_a_hash_and_says_so(tmp_path):
    path = write(tmp_path)
    out = tmp_path / "out"
    result = campaigns.run_campaign(campaigns.load_campaign(path), out, "serial", progress=False)
    assert result.notes == []
    # a second writer of an older version, without the lock, wrote the same flights again
    for part in (out / "flights").glob("controller=*/part-*.parquet"):
        shutil.copy(part, part.with_name("part-ffff" + part.name[4:]))
    dataset = campaigns.read_dataset(out)
    assert dataset.duplicates == 6 and len(dataset.rows) == 6 and dataset.rows["hash"].is_unique
    again = run_cli("campaign", str(path), "--out", str(out), "--serial", "--no-progress")
    assert again.returncode == 0
    assert "note: 6 duplicate row(s) of flights already read were ignored" in again.stderr
    assert "0 flown" in again.stdout and "of all 6," in again.stdout
