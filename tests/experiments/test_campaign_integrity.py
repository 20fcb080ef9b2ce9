"""Campaign folders under faults: one writer a folder, one row a flight hash, write errors apart
from flight outcomes, full and read-only disks, torn part files, kills during writes."""

import errno
import os
import shutil
import socket
import subprocess
import sys
import textwrap
import time

import pytest
from loopback import free_port

from slflc.experiments import campaign as campaigns, campaign_spec, campaign_store
from slflc.core.storage import StorageError

pytestmark = pytest.mark.slow  # campaigns in subprocesses, with faults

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
    rows = campaign_store.read_rows(out)
    assert len(rows) == expected and rows["hash"].is_unique
    return rows


def test_a_second_campaign_on_a_held_folder_is_one_line_and_exit_2(tmp_path):
    path = write(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    with campaign_store.FolderLock(out):
        busy = run_cli("campaign", str(path), "--out", str(out), "--serial", "--no-progress")
    assert busy.returncode == 2
    assert busy.stderr.count("\n") == 1 and "Traceback" not in busy.stderr
    assert busy.stderr.startswith(f"error: {out}: another slflc campaign is writing this folder "
                                  f"(pid {os.getpid()} since ")
    assert campaign_store.read_rows(out).empty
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
    result = campaigns.run_campaign(campaign_spec.load_campaign(path), out, "serial", progress=False)
    assert result.notes == []
    # a second writer of an older version, without the lock, wrote the same flights again
    for part in (out / "flights").glob("controller=*/part-*.parquet"):
        shutil.copy(part, part.with_name("part-ffff" + part.name[4:]))
    dataset = campaign_store.read_dataset(out)
    assert dataset.duplicates == 6 and len(dataset.rows) == 6 and dataset.rows["hash"].is_unique
    again = run_cli("campaign", str(path), "--out", str(out), "--serial", "--no-progress")
    assert again.returncode == 0
    assert "note: 6 duplicate row(s) of flights already read were ignored" in again.stderr
    assert "0 flown" in again.stdout and "of all 6," in again.stdout


SERIES = TINY + "[output]\ntime_series = true\n"


def series_readable(out):
    import pyarrow.parquet as pq

    files = sorted((out / "series").glob("*.parquet"))
    for f in files:
        pq.read_table(f)  # raises on a torn file
    return files


def no_temporaries(out):
    return [p for p in out.rglob(".*") if p.is_file() and ".tmp" in p.name]


@pytest.fixture
def small_tmpfs(tmp_path):
    """A 200 KiB tmpfs (room for three of TINY's time series), where this process may mount one
    (root); the test is skipped elsewhere (test_a_simulated_full_disk covers the same path)."""
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    if os.geteuid() != 0 or not shutil.which("mount"):
        pytest.skip("mounting a tmpfs needs root")
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(mnt)],
                          capture_output=True, text=True)
    if made.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({made.stderr.strip()})")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_a_full_tmpfs_is_one_line_exit_2_and_a_rerun_with_space_flies_each_flight_once(tmp_path, small_tmpfs):
    path = write(tmp_path, SERIES)
    out = small_tmpfs / "out"
    full = run_cli("campaign", str(path), "--out", str(out), "--serial", "--no-progress")
    assert full.returncode == 2
    assert full.stderr.count("\n") == 1 and "Traceback" not in full.stderr
    assert full.stderr.startswith(f"error: {out}/")
    assert "no space left on the device; free some space or choose another folder, and rerun" in full.stderr
    assert "fly on the next run" in full.stderr
    kept = len(campaign_store.read_rows(out))
    assert no_temporaries(out) == []
    series_readable(out)  # whatever was written is whole
    subprocess.run(["mount", "-o", "remount,size=16m", str(small_tmpfs)], check=True)
    again = run_cli("campaign", str(path), "--out", str(out), "--serial", "--no-progress")
    assert again.returncode == 0, again.stderr
    assert f"{6 - kept} flown" in again.stdout
    rows = flights_once(out, 6)
    assert (rows["exit_code"] == 0).all()
    assert len(series_readable(out)) == 6


def enospc(*args, **kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_a_simulated_full_disk_on_series_is_not_a_flight_result_and_flies_again(tmp_path, monkeypatch):
    import pandas as pd

    path = write(tmp_path, SERIES)
    out = tmp_path / "out"
    campaign = campaign_spec.load_campaign(path)
    real = pd.DataFrame.to_parquet
    written = []

    def to_parquet(self, target, *args, **kwargs):
        if "/series/" in str(target):
            if len(written) >= 2:
                enospc()
            written.append(target)
        return real(self, target, *args, **kwargs)

    monkeypatch.setattr(pd.DataFrame, "to_parquet", to_parquet)
    with pytest.raises(StorageError) as caught:
        campaigns.run_campaign(campaign, out, "serial", progress=False, flush_rows=1)
    message = str(caught.value)
    assert "\n" not in message and message.startswith(f"{out / 'series'}/")
    assert "no space left on the device" in message
    assert "2 flight(s) of this run written and kept; 1 flown but not written, and the 3 not flown" in message
    rows = campaign_store.read_rows(out)
    assert len(rows) == 2 and (rows["exit_code"] == 0).all()  # the write error is no row
    monkeypatch.setattr(pd.DataFrame, "to_parquet", real)
    result = campaigns.run_campaign(campaign, out, "serial", progress=False)
    assert result.skipped == 2 and result.flown == 4 and result.failed == 0
    assert len(result.rows) == 6 and result.rows["hash"].is_unique
    assert len(series_readable(out)) == 6


def test_a_read_only_law_folder_keeps_the_other_laws_rows_and_flies_its_own_again(tmp_path, monkeypatch):
    path = write(tmp_path)
    out = tmp_path / "out"
    campaign = campaign_spec.load_campaign(path)
    real = os.replace

    def replace(src, dst, *args, **kwargs):
        if "controller=flc" in str(dst):
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(dst))
        return real(src, dst, *args, **kwargs)

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(StorageError) as caught:
        campaigns.run_campaign(campaign, out, "serial", progress=False, flush_rows=2)
    message = str(caught.value)
    assert message.startswith(f"{out / 'flights' / 'controller=flc'}: permission denied; "
                              "make it writable or choose another folder, and rerun")
    rows = campaign_store.read_rows(out)
    assert set(rows["controller"]) == {"sl_flc"} and len(rows) >= 1
    assert no_temporaries(out) == []
    monkeypatch.setattr(os, "replace", real)
    result = campaigns.run_campaign(campaign, out, "serial", progress=False)
    assert result.skipped == len(rows) and len(result.rows) == 6 and result.rows["hash"].is_unique


def test_a_torn_or_empty_part_is_moved_aside_reported_and_its_flights_fly_again(tmp_path):
    path = write(tmp_path)
    out = tmp_path / "out"
    campaigns.run_campaign(campaign_spec.load_campaign(path), out, "serial", progress=False)
    torn, = (out / "flights" / "controller=flc").glob("part-*.parquet")
    torn.write_bytes(torn.read_bytes()[: torn.stat().st_size // 2])
    empty = out / "flights" / "controller=sl_flc" / "part-0-empty.parquet"
    empty.write_bytes(b"")
    assert len(campaign_store.read_rows(out)) == 3  # the reader skips what it cannot read
    again = run_cli("campaign", str(path), "--out", str(out), "--serial", "--no-progress")
    assert again.returncode == 0, again.stderr
    assert (f"note: {torn}: unreadable part file, moved aside to {torn.name}.corrupt; its flights "
            "fly again") in again.stderr
    assert f"note: {empty}: unreadable part file, moved aside to {empty.name}.corrupt" in again.stderr
    assert "3 flown on this process, 3 already done" in again.stdout
    assert torn.with_name(torn.name + ".corrupt").is_file() and not torn.exists()
    assert empty.with_name(empty.name + ".corrupt").is_file()
    flights_once(out, 6)


KILL_IN_SERIES = """
import os, signal, sys
import pandas as pd
from slflc.experiments import campaign as campaigns, campaign_spec

real = pd.DataFrame.to_parquet
calls = []

def to_parquet(self, target, *args, **kwargs):
    real(self, target, *args, **kwargs)
    if "/series/" in str(target):
        calls.append(target)
        if len(calls) == 3:  # the third series: half on disk, then killed
            with open(target, "r+b") as f:
                f.truncate(os.path.getsize(target) // 2)
            os.kill(os.getpid(), signal.SIGKILL)

pd.DataFrame.to_parquet = to_parquet
campaigns.run_campaign(campaign_spec.load_campaign(sys.argv[1]), sys.argv[2], "serial",
                       progress=False, flush_rows=1)
"""


def test_kill_9_during_a_series_write_leaves_no_unreadable_file(tmp_path):
    path = write(tmp_path, SERIES)
    out = tmp_path / "out"
    script = tmp_path / "kill.py"
    script.write_text(KILL_IN_SERIES)
    proc = subprocess.run([sys.executable, str(script), str(path), str(out)], timeout=120)
    assert proc.returncode == -9
    assert len(series_readable(out)) == 2  # the torn third is under a temporary name only
    assert len(no_temporaries(out)) == 1
    assert len(campaign_store.read_rows(out)) == 2
    result = campaigns.run_campaign(campaign_spec.load_campaign(path), out, "serial", progress=False)
    assert result.skipped == 2 and result.flown == 4
    assert no_temporaries(out) == []
    assert len(series_readable(out)) == 6
    flights_once(out, 6)


@pytest.mark.slow
def test_a_cluster_without_workers_for_the_stated_time_says_so_and_keeps_the_rows(tmp_path):
    path = write(tmp_path, TINY.replace("values = [1, 2, 3]", "values = [1, 2, 3, 4, 5, 6, 7, 8]"))
    out = tmp_path / "out"
    address = f"tcp://127.0.0.1:{free_port(socket.SOCK_STREAM)}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    scheduler = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host",
                                  "127.0.0.1", "--port", address.rsplit(":", 1)[1],
                                  "--no-dashboard"], **quiet)
    worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address,
                               "--nthreads", "1", "--no-nanny", "--no-dashboard"], **quiet)
    try:
        with campaigns.Engine(address) as engine:
            engine.no_workers_s = 2.0

            def lose_every_worker(row, writer):
                if worker.poll() is None:
                    worker.kill()  # kill -9: the cluster's only worker is gone
                    worker.wait()

            started = time.monotonic()
            with pytest.raises(campaigns.ClusterLost) as caught:
                campaigns.run_campaign(campaign_spec.load_campaign(path), out, progress=False,
                                       flush_rows=1, on_row=lose_every_worker, engine=engine)
            waited = time.monotonic() - started
    finally:
        for p in (worker, scheduler):
            if p.poll() is None:
                p.kill()
            p.wait(timeout=10)
    message = str(caught.value)
    assert message.startswith(f"--scheduler {address}: no workers for 2 s (")
    assert "start workers (or fly on the embedded LocalCluster) and rerun" in message
    assert "\n" not in message and waited < 30
    kept = campaign_store.read_rows(out)
    assert 1 <= len(kept) < 16 and f"{len(kept)} flight(s) of this run written and kept" in message
    result = campaigns.run_campaign(campaign_spec.load_campaign(path), out, "serial", progress=False)
    assert result.skipped == len(kept) and result.flown == 16 - len(kept)
    flights_once(out, 16)


def test_a_million_point_design_flies_its_first_flight_within_seconds(tmp_path):
    path = write(tmp_path, """
        name = "big"
        scenario = "case_III_wind.toml"
        controllers = ["flc"]
        [set]
        duration = 0.2
        [design]
        kind = "random"
        size = 1000000
        [factors.seed]
        low = 1
        high = 1000000000
        integer = true
    """)
    campaign = campaign_spec.load_campaign(path)
    assert campaign_spec.flight_count(campaign) == 1_000_000

    class Enough(Exception):
        pass

    def stop(row, writer):
        raise Enough

    started = time.monotonic()
    with pytest.raises(Enough):
        campaigns.run_campaign(campaign, tmp_path / "out", "serial", progress=False, flush_rows=1,
                               on_row=stop)
    assert time.monotonic() - started < 10  # the eager expansion took minutes before the first
    assert len(campaign_store.read_rows(tmp_path / "out")) == 1
    manifest = (tmp_path / "out" / "campaign.json").read_text()
    assert '"flights": 1000000' in manifest
