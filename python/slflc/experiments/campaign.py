"""Running a campaign: the flights not yet under DIR flown in this process, on an embedded
:class:`distributed.LocalCluster` or on an existing Dask scheduler (the :class:`Engine`), their
rows streamed into DIR/flights/ as they come. A flight's row depends only on its scenario and
seed, wherever it flies.

The campaign file and its flights are :mod:`slflc.experiments.campaign_spec`, one flight's row
:mod:`slflc.experiments.campaign_flight`, the dataset on disk
:mod:`slflc.experiments.campaign_store`.
"""

from __future__ import annotations

import math
import os
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from slflc.core.errors import InputError
from slflc.core.storage import StorageError, remove_temporaries, storage_error
from slflc.experiments import campaign_flight
from slflc.experiments.campaign_spec import Campaign, flight_count, iter_flights
from slflc.experiments.campaign_store import FolderLock, PartWriter, read_dataset, write_manifest

SCHEDULER_TIMEOUT_S = 10.0
WORKERS_TIMEOUT_S = 60.0
#: a cluster with no worker for this long (every one lost) ends the campaign: ClusterLost
NO_WORKERS_S = 60.0


class ClusterLost(InputError):
    """The cluster has had no worker for :attr:`Engine.no_workers_s`: what the user must fix
    (start workers, or fly on a LocalCluster), never a flight's outcome."""


def _connect(address: str):
    """A Client of the Dask scheduler at ``address`` with at least one worker; anything that is
    not one (a closed port, another server, a scheduler without workers) is an InputError naming
    ``--scheduler`` within the timeouts, never a hang."""
    import threading

    from distributed import Client

    result: dict = {}

    def attempt():
        try:
            client = Client(address, timeout=SCHEDULER_TIMEOUT_S)
            result["client"] = client
            client.wait_for_workers(1, timeout=WORKERS_TIMEOUT_S)
            result["ready"] = True
        except BaseException as exc:  # noqa: BLE001 - every failure becomes one line below
            result["error"] = exc

    thread = threading.Thread(target=attempt, daemon=True)
    thread.start()
    deadline = time.monotonic() + SCHEDULER_TIMEOUT_S + 5.0
    while thread.is_alive() and "client" not in result and time.monotonic() < deadline:
        thread.join(0.1)  # connected, failed, or still trying
    if "client" in result:
        thread.join(WORKERS_TIMEOUT_S + 5.0)
    if result.get("ready"):
        return result["client"]
    error = result.get("error")
    if "client" in result:
        detail = f"has no workers after {WORKERS_TIMEOUT_S:g} s"
    elif error is None:
        detail = f"no Dask scheduler answered within {SCHEDULER_TIMEOUT_S:g} s"
    else:
        detail = f"cannot reach it ({' '.join(str(error).split())[:200] or type(error).__name__})"
    raise InputError(f"--scheduler: {address}: {detail}")


class Engine:
    """Where flights run: ``"serial"`` (this process), an embedded LocalCluster (``None``, on
    ``workers`` processes, default all cores) or the Dask scheduler at ``scheduler``.

    Use as a context manager; :meth:`map` yields ``fn(item)`` results as they complete."""

    def __init__(self, scheduler: str | None = None, workers: int | None = None):
        self.scheduler, self.workers = scheduler, workers
        self.client = self.cluster = None
        self.description = "this process"
        self.n_workers = 1
        self.no_workers_s = NO_WORKERS_S
        self.where = "the embedded LocalCluster" if scheduler is None else f"--scheduler {scheduler}"

    def __enter__(self):
        if self.scheduler == "serial":
            return self
        import logging

        from distributed import Client, LocalCluster

        for name in ("distributed", "distributed.worker", "distributed.scheduler", "distributed.nanny"):
            logging.getLogger(name).setLevel(logging.ERROR)
        if self.scheduler is None:
            self.cluster = LocalCluster(n_workers=self.workers or os.cpu_count() or 1,
                                        threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.CRITICAL,
                                        # no dashboard, and its HTTP server (which starts
                                        # anyway) on a free port: no clash with another cluster
                                        scheduler_kwargs={"dashboard": False, "dashboard_address": ":0"})
            self.client = Client(self.cluster)
        else:
            self.client = _connect(self.scheduler)
        self.n_workers = max(1, len(self.client.scheduler_info(n_workers=-1)["workers"])) \
            if self.cluster is None else len(self.cluster.workers)
        self.client.run(_warm_up)  # every worker imports the simulator now, not on its first flight
        self.description = (f"a LocalCluster of {self.n_workers} workers" if self.cluster is not None
                            else f"the Dask scheduler at {self.scheduler} ({self.n_workers} workers)")
        return self

    def __exit__(self, *exc):
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def map(self, fn, items, *args, key=None, in_flight: int | None = None):
        """Yield ``fn(item, *args)`` for each item of the iterable ``items``, in the order they
        complete; on a cluster, at most ``in_flight`` tasks (default four a worker) are
        submitted ahead, so that a lazy ``items`` is consumed as the work goes.

        Raises
        ------
        ClusterLost
            When the cluster has had no worker for :attr:`no_workers_s` seconds.
        """
        if self.client is None:
            for item in items:
                yield fn(item, *args)
            return
        from distributed import as_completed

        limit = in_flight or 4 * self.n_workers
        source = iter(items)
        pending = as_completed()
        exhausted = False
        watch = _Workerless(self, pending)

        def top_up(up_to=limit):
            nonlocal exhausted
            while not exhausted and pending.count() < up_to:
                item = next(source, None)
                if item is None:
                    exhausted = True
                    return
                pending.add(self.client.submit(fn, item, *args, pure=False,
                                               key=None if key is None else key(item)))

        # a task a worker first, the rest once these are on their way: the workers start while
        # this thread makes them (on 256 flights, about a point less of overhead, measured)
        top_up(min(limit, self.n_workers))
        while not pending.is_empty():
            ready = pending.next_batch(block=False)
            for future in ready:
                try:
                    result = future.result(timeout=1.0)
                except TimeoutError:  # its result was on a worker that is gone: it runs again
                    pending.add(future)
                    continue
                future.release()
                yield result
            if ready:
                watch.since = None
                top_up()
                continue
            time.sleep(0.01)  # a short poll: the last results are taken as soon as they land
            top_up()
            watch.check()


class _Workerless:
    """How long an engine's cluster has had no worker, looked at once a second while its map
    waits; ClusterLost after the engine's ``no_workers_s``."""

    def __init__(self, engine: Engine, pending):
        self.engine, self.pending = engine, pending
        self.last_check, self.since = time.monotonic(), None

    def check(self) -> None:
        now = time.monotonic()
        if now - self.last_check < 1.0:
            return
        self.last_check = now
        e = self.engine
        if e.client.nthreads():
            self.since = None
        elif self.since is None:
            self.since = now
        elif now - self.since >= e.no_workers_s:
            raise ClusterLost(f"{e.where}: no workers for {e.no_workers_s:g} s "
                              f"({self.pending.count()} task(s) waiting); start workers (or "
                              "fly on the embedded LocalCluster) and rerun")


def _warm_up() -> str:
    """Run on every worker as the engine starts: Dask sends a function of an importable module by
    reference, so unpickling this one imports this module and, through its imports at the top,
    the flights' module and the simulator. The one import inside is the stability check's fit of
    the vehicle's response (SciPy's optimisers, half a second), which a worker would otherwise
    make in its first flight."""
    import scipy.optimize  # noqa: F401

    return campaign_flight.__name__


@dataclass
class CampaignResult:
    flights: int
    skipped: int
    flown: int
    failed: int
    refused: int
    elapsed_s: float
    engine: str
    rows: object = None  # the whole dataset (DataFrame) after the run
    notes: list = field(default_factory=list)  # what reading the folder found (duplicates, corrupt parts)
    hashes: set = field(default_factory=set)   # the campaign's flights' hashes


def run_campaign(campaign: Campaign, out_dir: str | Path, scheduler: str | None = None,
                 workers: int | None = None, progress: bool = True, flush_rows: int = 64,
                 flush_s: float = 5.0, on_row=None, engine: Engine | None = None) -> CampaignResult:
    """Fly the campaign's flights not yet under DIR and stream their rows into DIR/flights/.

    Parameters
    ----------
    campaign : Campaign
    out_dir : path
        The dataset's folder (made if missing); its rows are kept and their flights skipped.
    scheduler : str, optional
        "serial", None (an embedded LocalCluster) or a Dask scheduler's address.
    workers : int, optional
        The LocalCluster's processes (default: all cores).
    progress : bool
        A progress bar with the ETA.
    flush_rows, flush_s : int, float
        Write a part file every so many rows or seconds.
    on_row : callable, optional
        Called with each row after it is added (and the writer, to flush): for tests.
    engine : Engine, optional
        An engine already entered (its scheduler and workers win).
    """
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise storage_error(exc, out_dir) from None
    with FolderLock(out_dir):
        return _run_locked(campaign, out_dir, scheduler, workers, progress, flush_rows, flush_s,
                           on_row, engine)


def _run_locked(campaign, out_dir, scheduler, workers, progress, flush_rows, flush_s, on_row,
                engine) -> CampaignResult:
    from tqdm import tqdm

    started = time.perf_counter()
    remove_temporaries(out_dir)  # what a killed run left half-written (no writer runs now)
    total = flight_count(campaign)
    before = read_dataset(out_dir, quarantine=True)
    write_manifest(campaign, out_dir, total)
    run = _Run(campaign, set(before.rows["hash"]), PartWriter(out_dir, flush_rows, flush_s), on_row)
    series = str(out_dir / "series") if campaign.time_series else None
    own = engine is None
    if own and len(set(before.rows["hash"])) >= total:
        scheduler = "serial"  # every flight is already done: no cluster to start for none left
    engine = engine or Engine(scheduler, workers)
    try:
        if own:
            engine.__enter__()
        with tqdm(total=total, desc=f"slflc campaign {campaign.name}", unit="flight",
                  disable=not progress, leave=True) as run.bar:
            size = 1 if engine.client is None else campaign_flight.batch_size(total, engine.n_workers)
            chunks = _chunks(run.todo(), size, total, engine.n_workers)
            for rows in engine.map(campaign_flight.fly_batch, chunks, series,
                                   key=lambda t: f"flights-{t[0].hash[:16]}-{len(t)}-{uuid.uuid4().hex[:8]}"):
                if not run.take(rows):
                    break  # a full disk or a read-only folder: stop flying into it
    except (StorageError, ClusterLost) as exc:
        run.problem = run.problem or exc
    finally:
        try:
            run.writer.flush()
        except StorageError as exc:
            run.problem = run.problem or exc
        if own:
            engine.__exit__(None, None, None)
    if run.problem is not None:
        run.raise_problem(total)
    after = read_dataset(out_dir)
    return CampaignResult(flights=total, skipped=total - run.counts["flown"], flown=run.counts["flown"],
                          failed=run.counts["failed"], refused=run.counts["refused"],
                          elapsed_s=time.perf_counter() - started, engine=engine.description,
                          rows=after.rows,
                          notes=before.notes() + (after.notes() if after.duplicates else []),
                          hashes=run.seen)


class _Run:
    """One run of a campaign: the flights still to fly, the rows as they come and what stopped it."""

    def __init__(self, campaign: Campaign, done: set, writer: PartWriter, on_row):
        self.campaign, self.done, self.writer, self.on_row = campaign, done, writer, on_row
        self.counts = {"skipped": 0, "flown": 0, "failed": 0, "refused": 0, "unrecorded": 0}
        self.seen: set[str] = set()
        self.problem: Exception | None = None
        self.bar = None

    def todo(self):
        """The flights still to fly, as the design expands: the bar counts the ones found done
        (and a design's repeats of a flight) from the first second."""
        for f in iter_flights(self.campaign):
            if f.hash in self.done or f.hash in self.seen:
                self.counts["skipped"] += 1
                self.seen.add(f.hash)
                self.bar.update(1)
                continue
            self.seen.add(f.hash)
            self.counts["flown"] += 1
            yield f

    def take(self, rows: list[dict]) -> bool:
        """Write a batch's rows; False once a row could not be stored (the run must stop)."""
        for row in rows:
            self.bar.update(1)
            message = row.pop(campaign_flight.NOT_RECORDED, None)
            if message is not None:  # flown, not stored: it flies again next time
                self.counts["unrecorded"] += 1
                self.problem = self.problem or StorageError(*message)
                continue
            self.writer.add(row)
            self.counts["failed"] += row["exit_code"] == 1
            self.counts["refused"] += row["exit_code"] == 2
            if self.on_row is not None:
                self.on_row(row, self.writer)
        return self.problem is None

    def raise_problem(self, total: int) -> None:
        problem, writer = self.problem, self.writer
        lost = len(writer.buffer) + self.counts["unrecorded"]
        then = (f" ({writer.written} flight(s) of this run written and kept; {lost} flown but not "
                f"written, and the {total - self.counts['skipped'] - writer.written - lost} not "
                "flown, fly on the next run)")
        if isinstance(problem, StorageError):
            raise StorageError(problem.path, problem.reason, problem.remedy + then)
        raise type(problem)(f"{problem}{then}")


def _chunks(items, size: int, remaining: int = 0, workers: int = 1):
    """``items`` (an iterator) as lists of at most ``size``. Given how many items are still to
    come (``remaining``) and the ``workers``, each list is at most a third of a worker's share of
    what is left, so that the last tasks are single flights: no worker idles long while another
    finishes a large last batch."""
    chunk = []
    for item in items:
        chunk.append(item)
        share = math.ceil(remaining / (3 * workers)) if remaining > 0 else size
        if len(chunk) >= max(1, min(size, share)):
            yield chunk
            remaining -= len(chunk)
            chunk = []
    if chunk:
        yield chunk
