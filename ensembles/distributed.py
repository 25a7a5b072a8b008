"""Running the batches of an ensemble as tasks on a Dask distributed cluster.

Optional: this module needs ``dask[distributed]`` (the ``dask`` extra); nothing else in tiltti
imports it, and the in-process run stays the default. Each batch is one task. Every worker
process initialises its own Taichi runtime once (:class:`TaichiPerWorker`), builds the batch
runner once from its factory, and runs one batch at a time. Results come back to the client,
which writes each batch file as it arrives, so only the client needs the output folder. The
results equal those of the in-process run: a case's result depends on its configuration only, and
the batches are combined in case order whatever order they finish in.
"""

from __future__ import annotations

import os
import threading
import uuid
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import xarray as xr
from distributed import Client, LocalCluster, WorkerPlugin, as_completed

from tiltti.ensembles.run import Batch, BatchRunner, RunnerFactory, run_checked
from tiltti.ensembles.spec import RunSettings


class TaichiPerWorker(WorkerPlugin):
    """Initialise Taichi in each worker process when it joins, with the worker's thread count.

    ``TILTTI_THREADS`` is set to the worker's number of threads unless the environment already
    sets it; the cache folder comes from ``TILTTI_TAICHI_CACHE`` as in any tiltti process.
    """

    name = "tiltti-taichi"

    def setup(self, worker: Any) -> None:
        from tiltti.runtime import ensure_taichi

        os.environ.setdefault("TILTTI_THREADS", str(worker.state.nthreads))
        ensure_taichi()


# One runner per factory per worker process, and one batch at a time: a Taichi runtime is
# per process and not shared between threads.
_runners: dict[RunnerFactory, BatchRunner] = {}
_runner_lock = threading.Lock()


def run_batch_task(runner_factory: RunnerFactory, configurations: Sequence[Any],
                   settings: RunSettings, where: str) -> xr.Dataset:
    """The task of one batch on a worker: the process's runner runs and checks the batch."""
    with _runner_lock:
        if runner_factory not in _runners:
            _runners[runner_factory] = runner_factory()
        return run_checked(_runners[runner_factory], configurations, settings, where)


@dataclass(frozen=True)
class DaskExecutor:
    """A ``tiltti.ensembles.run.BatchExecutor`` that runs each batch as a task on ``client``.

    ``runner_factory`` must be picklable by reference (a class or a module-level function) so
    that each worker can build its own runner.
    """

    client: Client
    runner_factory: RunnerFactory

    def run(self, work: Sequence[tuple[Batch, list[Any]]],
            settings: RunSettings) -> Iterator[tuple[Batch, xr.Dataset]]:
        """Submit every batch; yield ``(batch, Dataset)`` in the order they finish."""
        run_id = uuid.uuid4().hex[:8]
        futures = {
            self.client.submit(run_batch_task, self.runner_factory, configurations, settings,
                               f"batch {batch.index}", key=f"tiltti-batch-{run_id}-{batch.index}",
                               pure=False): batch
            for batch, configurations in work
        }
        try:
            for future, result in as_completed(list(futures), with_results=True):
                yield futures[future], result
        finally:
            self.client.cancel(list(futures))


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None) -> Iterator[Client]:
    """A Dask client with :class:`TaichiPerWorker` registered; closed (with its cluster) on exit.

    Parameters
    ----------
    scheduler:
        Address of a running scheduler (``tcp://host:8786``).
    workers:
        Otherwise, start a local cluster of this many worker processes, one thread each.
    """
    if (scheduler is None) == (workers is None):
        raise ValueError("give exactly one of a scheduler address or a number of workers")
    if workers is not None and workers < 1:
        raise ValueError(f"workers = {workers}; allowed: 1 or more")
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
    client = Client(cluster if cluster is not None else scheduler)
    try:
        client.register_plugin(TaichiPerWorker())
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
