"""Where a campaign's tasks run, and what a worker process does once before its first.

Engines (:func:`open_engine`): :class:`InProcess` (one after another, here),
:class:`LocalPool` (a process pool on this machine's cores: the default; needs nothing
beyond the package), :class:`ExecutorEngine` (any concurrent.futures executor) and,
with the ``cluster`` extra, ``cluster.DaskEngine`` (tasks on a ``dask.distributed``
cluster). Each gives ``submit(fn, *args) -> concurrent.futures.Future``, ``abort()``
(Ctrl-C: cancel what has not finished) and ``close()``.

A worker process prepares a campaign's spring FMUs once (:func:`prepare_worker`): the
files from their bytes (no shared file system is assumed) into a folder of its own
machine, then one instance of each FMU initialised, which runs the FMU's own kernel
warm-up (``LeafSpringSlave.warm_up``: the compiled kernels loaded from this machine's
kernel cache, or compiled into it) in that process, before any case. A task then finds
the prepared FMUs by the set's digest (:func:`worker_fmus`).
"""
from __future__ import annotations

import atexit
import concurrent.futures as cf
import hashlib
import os
import shutil
import signal
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Optional

WARM_UP_DEFLECTION = 1e-3        # m: the warm-up instance's installed deflection
SETUP_TIMEOUT_S = 3600.0         # a task waits this long for its worker's preparation (a cold
                                 # compile of the kernels takes about a minute)
SETUP_START_S = 60.0             # ... and this long for the preparation to begin at all


class WorkerSetupError(RuntimeError):
    """A worker could not prepare the campaign's FMUs (its cases fail with this)."""


# --------------------------------------------------------------------------- the FMUs

@dataclass(frozen=True)
class SpringFmus:
    """The built spring FMUs of a campaign: design name -> (file name, content), and the
    folder they were built into on the client. ``digest`` (sha256 of names and
    contents) names the set on the workers."""
    files: Mapping[str, tuple[str, bytes]]
    source_dir: str

    @classmethod
    def build(cls, designs, folder) -> "SpringFmus":
        """Build (or reuse) one FMU per design into ``folder`` and read them."""
        from .cosim import build_fmus
        paths = build_fmus(designs, folder)
        return cls({d: (p.name, p.read_bytes()) for d, p in paths.items()}, str(Path(folder).resolve()))

    @property
    def digest(self) -> str:
        h = hashlib.sha256()
        for design in sorted(self.files):
            name, data = self.files[design]
            h.update(f"{design}\0{name}\0{len(data)}\0".encode())
            h.update(data)
        return h.hexdigest()


@dataclass
class _Prepared:
    """One FMU set in this process: where its files are, the warm-up report, or the error."""
    ready: threading.Event = field(default_factory=threading.Event)
    folder: Optional[Path] = None
    report: str = ""
    error: Optional[str] = None


# The FMU sets this worker process has prepared, by digest. Process-wide on purpose: the
# files and the warmed kernels belong to the process, and every task in it shares them.
_PREPARED: dict[str, _Prepared] = {}
_LOCK = threading.Lock()


def prepare_worker(fmus: SpringFmus, local: bool = False) -> _Prepared:
    """Write ``fmus`` into a folder of this process (or, ``local``, use the client's
    folder: the same machine) and warm each FMU once; thread-safe and done once per
    process and set — a second caller waits for the first. Raises WorkerSetupError."""
    with _LOCK:
        entry = _PREPARED.get(fmus.digest)
        owner = entry is None
        if owner:
            entry = _PREPARED[fmus.digest] = _Prepared()
    if owner:
        try:
            entry.folder = Path(fmus.source_dir) if local else _write_fmus(fmus)
            entry.report = _warm_up(entry.folder, fmus)
        except Exception as exc:
            entry.error = f"preparing the spring FMUs failed: {type(exc).__name__}: {exc}"
        finally:
            entry.ready.set()
    elif not entry.ready.wait(SETUP_TIMEOUT_S):
        raise WorkerSetupError(f"the spring FMUs were not ready after {SETUP_TIMEOUT_S:g} s")
    if entry.error:
        raise WorkerSetupError(entry.error)
    return entry


def worker_fmus(ref) -> _Prepared:
    """The prepared FMUs for a task: ``ref`` is the set's digest (prepared by the
    engine's worker set-up; waits for it) or the :class:`SpringFmus` themselves
    (prepared here if not yet)."""
    if isinstance(ref, SpringFmus):
        return prepare_worker(ref)
    deadline = time.monotonic() + SETUP_START_S
    while True:
        with _LOCK:
            entry = _PREPARED.get(ref)
        if entry is not None:
            break
        if time.monotonic() > deadline:
            raise WorkerSetupError(f"no spring FMUs {ref[:12]} on worker {worker_id()}: "
                                   "the worker set-up did not run")
        time.sleep(0.05)          # the set-up thread has not started yet
    if not entry.ready.wait(SETUP_TIMEOUT_S):
        raise WorkerSetupError(f"the spring FMUs were not ready after {SETUP_TIMEOUT_S:g} s")
    if entry.error:
        raise WorkerSetupError(entry.error)
    return entry


def _write_fmus(fmus: SpringFmus) -> Path:
    """The FMU files in a new folder of this process (removed when it exits)."""
    from leafspring_fmu.export import atomic_open
    folder = Path(tempfile.mkdtemp(prefix=f"vehicle_demo_fmus_{fmus.digest[:12]}_"))
    atexit.register(shutil.rmtree, folder, True)
    for name, data in fmus.files.values():
        with atomic_open(folder / name, "wb") as f:
            f.write(data)
    return folder


def _warm_up(folder: Path, fmus: SpringFmus) -> str:
    """Initialise one instance of each FMU (the FMU warms its kernels before its first
    spring of the process) and return what its log says about the kernels."""
    from .cosim import CosimError, SpringFMU
    start = time.perf_counter()
    notes = []
    for name, _ in fmus.files.values():
        fmu = SpringFMU(folder / name, "warm_up")
        try:
            fmu.initialize(WARM_UP_DEFLECTION)
            notes += [m for m in fmu.messages if "numba kernels" in m or "warm-up" in m]
        except CosimError as exc:
            raise WorkerSetupError(f"{name}: {exc}") from exc
        finally:
            fmu.close()
    return f"{time.perf_counter() - start:.1f} s; " + (" ".join(notes) or "kernels already warm")


def worker_id() -> str:
    """Who runs this task: the Dask worker's address, else ``local-pid-<pid>@<host>``."""
    try:
        from distributed import get_worker
        return get_worker().address
    except (ImportError, ValueError):
        import socket
        return f"local-pid-{os.getpid()}@{socket.gethostname()}"


# --------------------------------------------------------------------------- engines

class Engine:
    """Runs tasks. ``capacity``: tasks handed over at once; ``fmu_ref``: what a task
    gets to find the FMUs (a digest when the engine prepared its workers)."""
    description = ""
    capacity = 1 << 30
    fmu_ref = None

    def submit(self, fn, *args) -> cf.Future:
        raise NotImplementedError

    def abort(self) -> None:
        """Cancel the tasks that have not finished (Ctrl-C)."""

    def close(self) -> None:
        """Release the workers (after abort: without waiting)."""


class InProcess(Engine):
    """One task after another in this process (a serial reference, and debugging)."""
    description = "in this process"
    capacity = 1

    def __init__(self, fmus: Optional[SpringFmus] = None):
        if fmus is not None:
            prepare_worker(fmus, local=True)
            self.fmu_ref = fmus.digest

    def submit(self, fn, *args) -> cf.Future:
        fut = cf.Future()
        try:
            fut.set_result(fn(*args))
        except Exception as exc:
            fut.set_exception(exc)
        return fut


def _init_pool_worker(fmus: Optional[SpringFmus]) -> None:
    """Pool process start: leave Ctrl-C to the client (which cancels and terminates),
    prepare the FMUs (an error is kept and reported by the tasks, which would otherwise
    see a broken pool)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if fmus is not None:
        try:
            prepare_worker(fmus, local=True)
        except WorkerSetupError:
            pass


class LocalPool(Engine):
    """A process pool on this machine (spawn context): each process prepares the FMUs
    from the client's folder once when it starts. A pool broken by a process that died
    is replaced for the next task."""

    def __init__(self, workers: Optional[int], fmus: Optional[SpringFmus] = None, n_tasks: int = 0):
        self.workers = max(1, min(workers or os.cpu_count() or 1, n_tasks or 1 << 30))
        self.fmus = fmus
        self.fmu_ref = fmus.digest if fmus is not None else None
        self.description = f"local pool of {self.workers} process{'es' if self.workers > 1 else ''}"
        self._pool = self._new_pool()

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        import multiprocessing
        return cf.ProcessPoolExecutor(max_workers=self.workers,
                                      mp_context=multiprocessing.get_context("spawn"),
                                      initializer=_init_pool_worker, initargs=(self.fmus,))

    def submit(self, fn, *args) -> cf.Future:
        try:
            return self._pool.submit(fn, *args)
        except cf.process.BrokenProcessPool:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = self._new_pool()
            return self._pool.submit(fn, *args)

    def abort(self) -> None:
        terminate = getattr(self._pool, "terminate_workers", None)      # Python >= 3.14
        if terminate is not None:
            terminate()
        else:       # before 3.14 the processes are only reachable here (shutdown forgets them)
            for process in list((getattr(self._pool, "_processes", None) or {}).values()):
                process.terminate()
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._aborted = True

    def close(self) -> None:
        self._pool.shutdown(wait=not getattr(self, "_aborted", False), cancel_futures=True)


class ExecutorEngine(Engine):
    """Any concurrent.futures executor (the caller owns it); the tasks carry the FMUs."""

    def __init__(self, executor: cf.Executor, fmus: Optional[SpringFmus] = None):
        self.executor = executor
        self.fmu_ref = fmus
        self.description = type(executor).__name__
        self._futures: list[cf.Future] = []

    def submit(self, fn, *args) -> cf.Future:
        fut = self.executor.submit(fn, *args)
        self._futures.append(fut)
        return fut

    def abort(self) -> None:
        for fut in self._futures:
            fut.cancel()


def open_engine(workers: Optional[int] = None, executor: Optional[cf.Executor] = None,
                scheduler: Optional[str] = None, client=None, fmus: Optional[SpringFmus] = None,
                n_tasks: int = 0) -> Engine:
    """The engine for a campaign: ``client`` or ``scheduler`` (address or "local"):
    Dask; else ``executor``; else ``workers`` = 0: in this process; else a local pool."""
    if client is not None or scheduler is not None:
        try:
            from .cluster import DaskEngine
        except ImportError as exc:
            raise ImportError(f"running on a Dask cluster needs dask.distributed ({exc}); "
                              "install the 'cluster' extra: pip install 'leafspring-fmu[cluster]'"
                              ) from exc
        return DaskEngine(client=client, scheduler=scheduler, workers=workers, fmus=fmus)
    if executor is not None:
        return ExecutorEngine(executor, fmus)
    if workers == 0:
        return InProcess(fmus)
    return LocalPool(workers, fmus, n_tasks)
