"""Fly a campaign through Dask's futures API: a ``LocalCluster`` here, or the cluster of ``--scheduler``.

One code path for both: the plan's missing flights are cut into batches, each batch is one task (so the per-task cost
of the scheduler is shared by many flights), and the client stores each batch's rows the moment they arrive. The
scheduler retries a task once after its worker dies (``allowed-failures`` 1; Dask's default is 3); a second death
records its flights as failed, with the reason. Ctrl-C (SIGINT) or SIGTERM cancels what is still running, keeps every
stored row, and ``--resume`` later flies only the flights not yet stored.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from tqdm import tqdm

from sitl.lifecycle import kill_descendants
from sitl.offline.campaign.flights import STATUS_FAILED, failed_rows, fly_batch
from sitl.offline.campaign.spec import CampaignSpec, PlannedFlight
from sitl.offline.campaign.store import FLIGHTS, CampaignStore
from sitl.version import package_version

PROGRESS_MODES = ("bar", "lines", "none")
#: Loop throughput used to size batches [physics steps/s per worker] (benchmarks/closed_loop.py measures more).
_STEPS_PER_S = {"truth": 1.0e6, "ekf": 4.0e5}
_TARGET_TASK_S = 2.0
_TASKS_PER_WORKER = 16  # the last task of a worker is then at most 1/16 of its share: a short tail


@dataclass(frozen=True)
class RunSummary:
    """What a run did: flights in the plan, stored (this run and before), failed among them, wall time [s]."""

    flights_total: int
    flights_done: int
    flights_failed: int
    flights_this_run: int
    wall_s: float
    out: str
    workers: int
    interrupted: bool = False
    stop_signal: int | None = None  # SIGINT or SIGTERM when interrupted


def batch_size(spec: CampaignSpec, flights: int, workers: int) -> int:
    """Flights per task: the spec's ``batch_flights``, else about ``_TARGET_TASK_S`` of compute, but at least
    ``_TASKS_PER_WORKER`` tasks per worker so the load balances."""
    if spec.batch_flights:
        return spec.batch_flights
    per_flight_s = spec.duration_s * 1000.0 / min(_STEPS_PER_S[nav] for nav in spec.factors["nav"])
    by_time = max(1, int(_TARGET_TASK_S / per_flight_s))
    by_balance = max(1, math.ceil(flights / (workers * _TASKS_PER_WORKER)))
    return max(1, min(by_time, by_balance))


@contextmanager
def dask_client(scheduler: str | None, workers: int) -> Iterator[object]:
    """A client of ``scheduler`` (``tcp://host:port``), or of a new ``LocalCluster`` of ``workers`` processes with
    one thread each; the scheduler retries a task once after its worker dies."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler is None:
        print(f"campaign: starting a local cluster of {workers} workers", file=sys.stderr, flush=True)
        with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address="127.0.0.1:0",
            )  # any free port
        try:
            client = Client(cluster)
        except BaseException:  # interrupted while connecting: the workers go too
            cluster.close()
            raise
    else:
        cluster = None
        client = Client(scheduler, timeout=30)
        client.run_on_scheduler(_allow_one_retry)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            try:
                cluster.close()
                kill_descendants()  # a worker still on its way out does not outlive the client
            except Exception as error:
                print(
                    f"campaign: closing the local cluster: {type(error).__name__}: {error}; killing its processes",
                    file=sys.stderr,
                    flush=True,
                )
                kill_descendants()


def _allow_one_retry(dask_scheduler: object) -> None:
    dask_scheduler.allowed_failures = 1  # type: ignore[attr-defined]


def run_campaign(spec: CampaignSpec, store: CampaignStore, client: object, progress: str = "bar") -> RunSummary:
    """Fly the flights of ``spec`` not yet in ``store`` on ``client``'s cluster, storing rows as they arrive."""
    from distributed import as_completed

    version = package_version()
    start = time.perf_counter()
    plan = spec.plan()
    stored = store.stored_ids()
    todo = [f for f in plan if f.flight_id not in stored]
    workers = len(client.scheduler_info(n_workers=-1)["workers"])  # type: ignore[attr-defined]
    if workers == 0:
        print("campaign: waiting for a worker to join the scheduler", file=sys.stderr, flush=True)
        client.wait_for_workers(1)  # type: ignore[attr-defined]
        workers = len(client.scheduler_info(n_workers=-1)["workers"])  # type: ignore[attr-defined]
    size = batch_size(spec, len(todo), workers)
    batches = [todo[i : i + size] for i in range(0, len(todo), size)]
    failed_before = _failed_count(store)
    done, failed, interrupted = len(stored), failed_before, False
    bar = tqdm(
        total=len(plan), initial=len(stored), unit=" flights", file=sys.stderr, disable=progress != "bar", smoothing=0.1
    )
    if progress == "lines":
        print(
            f"campaign {spec.name}: {len(todo)} flights to fly of {len(plan)} in {len(batches)} tasks on "
            f"{workers} workers",
            file=sys.stderr,
            flush=True,
        )
    futures = {
        client.submit(
            fly_batch,
            batch,
            spec.metrics,
            version,
            spec.spec_hash,  # type: ignore[attr-defined]
            key=f"campaign-{spec.spec_hash}-{batch[0].flight_id}",
            pure=False,
        ): batch
        for batch in batches
    }
    interrupt = _Interrupt()
    try:
        with interrupt.installed():
            for future in as_completed(futures):
                batch = futures.pop(future)
                rows = _rows_of(future, batch, version, spec.spec_hash)
                with interrupt.shielded():  # a batch is stored whole or not at all
                    store.append(rows)
                    done += len(rows)
                    failed += sum(r["status"] == STATUS_FAILED for r in rows)
                bar.update(len(rows))
                if progress == "lines":
                    print(f"stored {done}/{len(plan)} flights ({failed} failed)", file=sys.stderr, flush=True)
    except KeyboardInterrupt:
        interrupted = True
        client.cancel(list(futures))  # type: ignore[attr-defined]
    finally:
        bar.close()
    if not interrupted:
        store.compact()
    return RunSummary(
        flights_total=len(plan),
        flights_done=done,
        flights_failed=failed,
        flights_this_run=done - len(stored),
        wall_s=time.perf_counter() - start,
        out=str(store.root),
        workers=workers,
        interrupted=interrupted,
        stop_signal=interrupt.signum if interrupted else None,
    )


class _Interrupt:
    """SIGINT and SIGTERM as KeyboardInterrupt, except inside :meth:`shielded` (then raised once the block is done).
    Arrow's own temporary SIGINT handler is turned off: it could take the signal during a write and drop it."""

    def __init__(self) -> None:
        self.requested = False
        self.shield = False
        self.signum: int | None = None

    def _handle(self, signum: int, frame: object) -> None:
        self.requested = True
        self.signum = self.signum or signum
        if not self.shield:
            raise KeyboardInterrupt

    @contextmanager
    def installed(self) -> Iterator[None]:
        import pyarrow

        if threading.current_thread() is not threading.main_thread():
            yield
            return
        pyarrow.enable_signal_handlers(False)
        previous = {signum: signal.signal(signum, self._handle) for signum in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield
        finally:
            for signum, handler in previous.items():
                signal.signal(signum, handler)
            pyarrow.enable_signal_handlers(True)

    @contextmanager
    def shielded(self) -> Iterator[None]:
        self.shield = True
        try:
            yield
        finally:
            self.shield = False
        if self.requested:
            raise KeyboardInterrupt


def _rows_of(future: object, batch: list[PlannedFlight], version: str, spec_hash: str) -> list[dict]:
    try:
        return future.result()  # type: ignore[attr-defined]
    except Exception as error:
        return failed_rows(batch, f"{type(error).__name__}: {error}", version, spec_hash)


def _failed_count(store: CampaignStore) -> int:
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    if not store.stored_ids():
        return 0
    status = pq.read_table(store.root / FLIGHTS, columns=["status"]).column("status")
    return int(pc.sum(pc.equal(status, STATUS_FAILED)).as_py() or 0)
