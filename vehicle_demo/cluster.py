"""A campaign's tasks on a Dask cluster (``dask.distributed``; the ``cluster`` extra).

The client connects to a running scheduler (``--scheduler tcp://host:8786``) or starts
a LocalCluster of worker processes on this machine (``--scheduler local``). A worker
plugin brings the campaign's spring FMUs to every worker, present and joining later, as
bytes, and warms them there once (``workers.prepare_worker``, in a thread of the worker,
so its event loop keeps answering the scheduler during a cold compile); a task waits for
that before its case. Cases are submitted as impure tasks (a retry is a new task).
"""
from __future__ import annotations

import concurrent.futures as cf
import os
import signal
import threading
from typing import Optional

from distributed import Client, LocalCluster
from distributed.diagnostics.plugin import WorkerPlugin

from .workers import Engine, SpringFmus, WorkerSetupError, prepare_worker


class PrepareFmus(WorkerPlugin):
    """On each worker: write the campaign's FMUs from their bytes and warm them, once."""
    idempotent = True            # registering the same set again does not redo a worker

    def __init__(self, fmus: SpringFmus):
        self.fmus = fmus

    def setup(self, worker):
        threading.Thread(target=self._prepare, name="vehicle_demo_fmus", daemon=True).start()

    def _prepare(self):
        try:
            prepare_worker(self.fmus)
        except WorkerSetupError:
            pass                 # kept by prepare_worker; the worker's tasks report it


class DaskEngine(Engine):
    """Tasks on a Dask cluster: ``client``, or a new client of ``scheduler`` (an address,
    or "local": a LocalCluster of ``workers`` single-threaded processes, closed with the
    engine)."""

    def __init__(self, client: Optional[Client] = None, scheduler: Optional[str] = None,
                 workers: Optional[int] = None, fmus: Optional[SpringFmus] = None):
        self._own_client = client is None
        self._cluster = None
        if client is None:
            if scheduler == "local":
                self._cluster = _local_cluster(workers or os.cpu_count() or 1)
                client = Client(self._cluster)
            else:
                client = Client(scheduler, timeout="30s")
        self.client = client
        self.description = f"dask {client.scheduler.address}"
        try:
            if fmus is not None:
                client.register_plugin(PrepareFmus(fmus), name=f"vehicle_demo_fmus_{fmus.digest[:16]}")
                self.fmu_ref = fmus.digest
        except BaseException:
            self.close()
            raise
        self._executor = client.get_executor(pure=False)

    def submit(self, fn, *args) -> cf.Future:
        return self._executor.submit(fn, *args)

    def abort(self) -> None:
        self._executor.shutdown(wait=False)          # cancels every task not finished

    def close(self) -> None:
        if self._own_client:
            self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def _local_cluster(n_workers: int) -> LocalCluster:
    """A LocalCluster whose processes ignore Ctrl-C (they inherit the ignored SIGINT of
    their start): the terminal's Ctrl-C reaches the whole process group, and the client
    alone is to answer it, by cancelling the tasks and closing the cluster."""
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                            dashboard_address=None)
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)
