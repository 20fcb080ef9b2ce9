"""A campaign's dataset on disk: DIR/flights/controller=LAW/part-*.parquet, one row a flight
hash, written by one process at a time (the folder's lock), each part whole (a temporary renamed),
an unreadable part moved aside, and DIR/campaign.json, the manifest."""

from __future__ import annotations

import json
import os
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from slflc.core.errors import InputError
from slflc.core.storage import StorageError, replacing, storage_error, write_text
from slflc.experiments.campaign_flight import METRICS
from slflc.experiments.campaign_spec import ROW_VERSION, Campaign, iter_flights

FLIGHTS_DIR = "flights"


@dataclass
class Dataset:
    """The rows under DIR/flights/, one a hash, and what reading them found."""

    rows: object                 # a DataFrame with its controller, one row a hash
    duplicates: int = 0          # rows of a hash seen before (two writers, an old bug), dropped
    corrupt: list = field(default_factory=list)  # part files that could not be read: (path, moved to)

    def notes(self) -> list[str]:
        """One line per thing the reader did that changes what the folder says."""
        out = []
        if self.duplicates:
            out.append(f"{self.duplicates} duplicate row(s) of flights already read were ignored "
                       "(one row a flight hash)")
        for path, moved in self.corrupt:
            out.append(f"{path}: unreadable part file, " + (
                f"moved aside to {moved.name}; its flights fly again" if moved else
                "skipped (the next campaign run moves it aside and flies its flights again)"))
        return out


def read_dataset(out_dir: str | Path, quarantine: bool = False) -> Dataset:
    """Every row written under DIR/flights/, one a flight hash (the first written wins).

    A part file that cannot be read is skipped, and with ``quarantine`` (the campaign holding
    the folder's lock) renamed to ``*.corrupt`` so that its flights fly again.
    """
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq

    root = Path(out_dir) / FLIGHTS_DIR
    frames, corrupt = [], []
    for part in sorted(root.glob("controller=*/part-*.parquet"), key=lambda p: p.name):
        try:
            frame = pq.read_table(part).to_pandas()
            if "hash" not in frame.columns:
                raise ValueError("no hash column")
        except PermissionError as exc:
            raise StorageError(part, "permission denied reading it", "make it readable and rerun") from exc
        except (OSError, ValueError, TypeError, pa.ArrowException) as exc:  # a torn or foreign file
            corrupt.append((part, _quarantine(part, exc) if quarantine else None))
            continue
        frame.insert(0, "controller", part.parent.name.split("=", 1)[1])
        frames.append(frame)
    if not frames:
        return Dataset(pd.DataFrame(columns=["hash", "controller", *METRICS, "exit_status",
                                             "exit_code"]), 0, corrupt)
    rows = pd.concat(frames, ignore_index=True)
    duplicated = rows["hash"].duplicated(keep="first")
    return Dataset(rows[~duplicated].reset_index(drop=True), int(duplicated.sum()), corrupt)


def _quarantine(part: Path, exc: BaseException) -> Path:
    target = part.with_name(part.name + ".corrupt")
    try:
        os.replace(part, target)
    except OSError as err:
        raise storage_error(err, part, f" (it is unreadable: {type(exc).__name__}; move it aside "
                            "and its flights fly again)") from None
    return target


def read_rows(out_dir: str | Path):
    """Every row written under DIR/flights/ (a DataFrame; empty if none), with its controller,
    one a flight hash (see :func:`read_dataset`)."""
    return read_dataset(out_dir).rows


def done_hashes(out_dir: str | Path) -> set[str]:
    """The hashes of the flights already written under DIR."""
    return set(read_dataset(out_dir).rows["hash"])


LOCK_FILE = ".campaign.lock"


class FolderInUse(InputError):
    """Another process holds the campaign folder's lock."""


class FolderLock:
    """One writer a campaign folder: an advisory lock (``flock``) on DIR/.campaign.lock, which
    the kernel drops when its process ends however it ends (a kill -9 leaves no stale lock).
    A second campaign on the folder is a :class:`FolderInUse` naming the holder."""

    def __init__(self, out_dir: Path):
        self.path = Path(out_dir) / LOCK_FILE
        self.fd: int | None = None

    def __enter__(self):
        import fcntl

        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise storage_error(exc, self.path.parent) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 200).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise FolderInUse(f"{self.path.parent}: another slflc campaign is writing this folder "
                              f"({holder}); wait for it to end or choose another --out") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()} since {time.strftime('%Y-%m-%d %H:%M:%S')}".encode())
        self.fd = fd
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            os.close(self.fd)  # closing drops the lock
            self.fd = None


class PartWriter:
    """Rows into DIR/flights/controller=LAW/part-*.parquet, a file a flush, each written to a
    hidden temporary file and renamed, so that a killed campaign leaves only whole files.

    A law whose part cannot be written keeps its rows in the buffer (the other laws' are
    written) and :meth:`flush` raises the :class:`StorageError`."""

    def __init__(self, out_dir: Path, flush_rows: int = 64, flush_s: float = 5.0):
        self.root = Path(out_dir) / FLIGHTS_DIR
        self.flush_rows, self.flush_s = flush_rows, flush_s
        self.buffer: list[dict] = []
        self.last = time.monotonic()
        self.written = 0

    def add(self, row: dict) -> None:
        self.buffer.append(row)
        if len(self.buffer) >= self.flush_rows or time.monotonic() - self.last >= self.flush_s:
            self.flush()

    def flush(self) -> None:
        import pandas as pd

        self.last = time.monotonic()
        if not self.buffer:
            return
        frame = pd.DataFrame(self.buffer)
        kept: list[dict] = []
        error: StorageError | None = None
        for law, rows in frame.groupby("controller", sort=True):
            folder = self.root / f"controller={law}"
            name = f"part-{time.time_ns():x}-{uuid.uuid4().hex[:8]}.parquet"
            try:
                with replacing(folder / name) as tmp:
                    rows.drop(columns=["controller"]).to_parquet(tmp, index=False)
            except StorageError as exc:
                error = error or StorageError(folder, exc.reason, exc.remedy)
                kept.extend(r for r in self.buffer if r["controller"] == law)
                continue
            except Exception as exc:  # noqa: BLE001 - Arrow's errors writing
                error = error or storage_error(exc, folder)
                kept.extend(r for r in self.buffer if r["controller"] == law)
                continue
            self.written += len(rows)
        self.buffer = kept
        if error is not None:
            raise error


def write_manifest(campaign: Campaign, out_dir: Path, flights: int) -> None:
    manifest = {"name": campaign.name, "source": campaign.source, "design": campaign.design,
                "controllers": campaign.controllers,
                "factors": [f.path for f in campaign.factors], "report_axes": campaign.report_axes,
                "flights": flights, "row_version": ROW_VERSION}
    write_text(out_dir / "campaign.json", json.dumps(manifest, indent=2))


def campaign_rows(campaign: Campaign, rows, hashes: set | None = None):
    """The rows of ``rows`` that belong to ``campaign`` (a DIR may hold earlier campaigns');
    ``hashes``, when given, are its flights' (a :class:`CampaignResult`'s), saving an expansion."""
    hashes = hashes if hashes is not None else {f.hash for f in iter_flights(campaign)}
    return rows[rows["hash"].isin(hashes)].reset_index(drop=True)
