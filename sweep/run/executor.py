"""Where batches run. The driver needs only ``map_batches(fn, batches, on_progress)``: an
iterator of ``fn(batch)`` results in completion order (``on_progress(key, steps)``: a
running batch's chunk reports, `sweep.run.monitor`), and ``workers`` (how many batches
can run at once, to size them). `make_executor` builds one from the ``--executor`` options; use it as
a context manager (a Dask executor holds a client and maybe a cluster).

`LocalExecutor(1)` runs batches in this process, one after the other (no start-up cost, and
tests can monkeypatch the solver). `LocalExecutor(n > 1)` uses a process pool with the
"spawn" start method (a fresh interpreter: no forked Taichi or BLAS state), so each worker
holds its own dynamics runtime and cache of static states. ``fn`` and the batches must be
picklable; only the parent writes files.

A pool worker exits by itself when its parent dies (a SIGKILLed run leaves no orphans that
keep computing). It ignores SIGINT (a terminal's Ctrl-C reaches the whole process group).
When the parent is told to stop (`sweep.run.interrupt`) it sets an event the workers'
batches watch between chunks: a taichi batch then returns its state (within about a chunk,
at most `STOP_GRACE_S`), which the parent writes; a batch still running after that is
terminated and abandoned, never half-written (only the parent writes). The workers' chunk
reports reach the parent through a queue.

`DaskExecutor` runs the batches as tasks on dask.distributed: a `LocalCluster` of worker
processes (one thread each) when no scheduler address is given, else the cluster of that
scheduler. A backend that needs a set-up in every worker (`sweep.run.backend_setup`:
Taichi's runtime for the run's arch) gets a worker plugin that runs it once per worker
process (also on workers that join later), on a thread of its own that then runs the
worker's batches (Taichi compiles only on the thread that initialised it); this module
knows no backend.
Each batch is one task (``pure=False``); its result comes back to the parent, which alone
writes files. A task that Dask retries (its worker died) returns at most one result,
which `as_completed` yields once, so nothing is written twice and a worker never leaves a
half-written file: exactly-once output is the driver's, as with the process pool (it
writes each case once and would drop a case id delivered twice).

A worker lost in the middle of a run (killed, its node gone) costs nothing but time: the
scheduler hands its batches, and the finished results it held that the parent had not yet
fetched, to the other workers (a worker's nanny starts a new process in its place), and
the run ends as if nothing happened. Dask gives up on a batch whose workers died more than
``distributed.scheduler.allowed-failures`` times (default 3; a batch waiting in a dying
worker's queue counts too), and, where ``distributed.scheduler.no-workers-timeout`` is set,
on a batch left that long without any worker: both reach the driver as `WorkerLostError`
(the CLI exits 1; the finished cases are kept, ``--resume`` computes the rest). Without
that timeout, a cluster left with no worker at all waits for one to join.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, CancelledError, ProcessPoolExecutor, ThreadPoolExecutor, wait
from typing import Any

from sweep.errors import InputError
from sweep.run import monitor
from sweep.run.backend_setup import check_arch, worker_setup
from sweep.run.interrupt import (children_ignore_sigint, deferred, ignore_interrupts_in_worker, raise_if_pending,
                                 stop_pending)

_PARENT_POLL_S = 1.0
_POLL_S = 0.2  # how often the parent looks for chunk reports and a stop
# How long a stopping parent waits for its workers' batches to hand back their state (a
# chunk is about a second; the first one of a process also compiles the kernels).
STOP_GRACE_S = 30.0


def _init_worker(parent_pid: int, stop_event=None, reports=None) -> None:  # noqa: ANN001 - mp primitives
    _watch_parent(parent_pid)
    monitor.configure(report=(lambda key, steps: reports.put((key, steps))) if reports is not None else None,
                      stop=stop_event.is_set if stop_event is not None else None)


def _drain(reports, on_progress) -> None:  # noqa: ANN001
    if reports is None:
        return
    import queue

    while True:
        try:
            key, steps = reports.get_nowait()
        except (queue.Empty, OSError, ValueError):
            return
        on_progress(key, steps)


def _watch_parent(parent_pid: int) -> None:
    ignore_interrupts_in_worker()

    def watch() -> None:
        while True:
            time.sleep(_PARENT_POLL_S)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


# How long a Dask client waits for a scheduler (``--scheduler-timeout``).
DEFAULT_SCHEDULER_TIMEOUT_S = 10.0
EXECUTORS = ("local", "dask")


class WorkerLostError(RuntimeError):
    """A worker died (or the scheduler went away) while a batch ran, and the executor gave
    the batch up (Dask: after ``allowed-failures`` lost workers, or no worker left): the
    finished cases are kept, the run can be resumed."""


class LocalExecutor:
    kind = "local"

    def __init__(self, workers: int = 1):
        if workers < 1:
            raise ValueError("workers must be >= 1")
        self.workers = int(workers)

    def describe(self) -> dict[str, Any]:
        return {"executor": "local", "workers": self.workers}

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def close(self) -> None:
        pass

    def map_batches(self, fn: Callable[[Any], Any], batches: Iterable[Any],
                    on_progress: Callable[[str, int], None] | None = None) -> Iterator[Any]:
        batches = list(batches)
        if self.workers == 1 or len(batches) <= 1:
            # in this process: reports straight to the caller; a stop is a pending signal
            monitor.configure(report=on_progress, stop=stop_pending)
            try:
                for b in batches:
                    yield fn(b)
            finally:
                monitor.configure()
            return
        ctx = multiprocessing.get_context("spawn")
        stop_event = ctx.Event()
        reports = ctx.Queue() if on_progress is not None else None
        pool = ProcessPoolExecutor(max_workers=min(self.workers, len(batches)), mp_context=ctx,
                                   initializer=_init_worker, initargs=(os.getpid(), stop_event, reports))
        with deferred():  # a signal here (or while the caller writes a result) stops the workers gently
            try:
                # The processes start at the submissions: they ignore SIGINT from their first
                # instruction (the initializer ignores it too, for processes started later).
                with children_ignore_sigint():
                    pending = {pool.submit(fn, b) for b in batches}
                while pending and not stop_pending():
                    done, pending = wait(pending, timeout=_POLL_S, return_when=FIRST_COMPLETED)
                    _drain(reports, on_progress or (lambda k, n: None))
                    for f in done:
                        yield f.result()
                if pending:
                    yield from _stop_gently(pool, pending, stop_event, reports, on_progress)
            except BaseException:  # an error (or the iterator dropped): stop the running batches now
                _terminate_workers(pool)
                raise
            finally:
                # Also on an error or an abandoned iterator: drop what has not started.
                pool.shutdown(wait=True, cancel_futures=True)
        raise_if_pending()


def _stop_gently(pool: ProcessPoolExecutor, pending: set, stop_event, reports, on_progress) -> Iterator[Any]:  # noqa: ANN001
    """The workers' batches asked to stop: the results (finished batches or their states,
    `sweep.run.monitor.BatchSuspension`) that come back within `STOP_GRACE_S`."""
    stop_event.set()
    running = {f for f in pending if not f.cancel()}
    deadline = time.monotonic() + STOP_GRACE_S
    while running and time.monotonic() < deadline:
        done, running = wait(running, timeout=_POLL_S, return_when=FIRST_COMPLETED)
        _drain(reports, on_progress or (lambda k, n: None))
        for f in done:
            if not f.cancelled() and f.exception() is None:
                yield f.result()
    if running:
        _terminate_workers(pool)


def _terminate_workers(pool: ProcessPoolExecutor) -> None:
    """SIGTERM to the pool's processes (the pool has no public way to stop running tasks)."""
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        if proc.is_alive():
            proc.terminate()


# --- Dask ------------------------------------------------------------------------------------

# One batch at a time per worker process, whatever its thread count: the worker's cache of
# static states is per process and not meant for concurrent use.
_TASK_LOCK = threading.Lock()
# A backend's worker set-up (`sweep.run.backend_setup.worker_setup`; Taichi: its runtime)
# must run on the thread that then runs the batches, and Dask runs tasks on threads of its
# own pool: a worker process with a set-up runs its batches on one dedicated thread, started
# (and the set-up run on it) by the worker plugin.
_setup_thread: ThreadPoolExecutor | None = None
_setup_done: str | None = None  # name of the set-up that ran


def _start_setup_thread(setup) -> None:  # noqa: ANN001 - sweep.run.backend_setup.WorkerSetup
    global _setup_thread, _setup_done
    if _setup_thread is None:
        _setup_thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="pantosweep-worker")
    _setup_thread.submit(setup.fn).result()  # raises where this worker cannot serve the backend
    _setup_done = setup.name


def _run_serialised(fn: Callable[[Any], Any], batch: Any) -> Any:
    with _TASK_LOCK:
        if _setup_thread is not None:
            return _setup_thread.submit(fn, batch).result()
        return fn(batch)


def _worker_plugin(ws):  # noqa: ANN001 - sweep.run.backend_setup.WorkerSetup
    """A `distributed.WorkerPlugin` whose set-up starts this worker's batch thread and runs
    the backend's set-up ``ws`` on it, once per worker process (again: a no-op where it is
    idempotent, as Taichi's for the same arch is)."""
    from distributed import WorkerPlugin

    class BackendSetup(WorkerPlugin):
        name = ws.name

        def __init__(self, backend_setup):  # noqa: ANN001
            self.backend_setup = backend_setup

        def setup(self, worker) -> None:  # noqa: ANN001 - distributed.Worker
            from sweep.run import executor

            executor._start_setup_thread(self.backend_setup)

    return BackendSetup(ws)


class DaskExecutor:
    """Batches as tasks on dask.distributed (see the module docstring).

    scheduler_address : ``tcp://HOST:PORT`` of a running scheduler; None starts a
        `LocalCluster` of ``n_workers`` processes (default: the CPU count), one thread each
    worker_setup : the backend's set-up for every worker (`sweep.run.backend_setup.worker_setup`;
        None: nothing to set up)
    timeout_s : how long to wait for the scheduler
    """

    kind = "dask"

    def __init__(self, scheduler_address: str | None = None, n_workers: int | None = None, *,
                 worker_setup=None, timeout_s: float = DEFAULT_SCHEDULER_TIMEOUT_S):
        try:
            import distributed
        except ImportError:

            raise InputError("--executor dask needs dask.distributed, which is not installed: "
                             "pip install 'pantosweep[dask]' (or 'dask[distributed]')") from None
        if n_workers is not None and n_workers < 1:
            raise ValueError("n_workers must be >= 1")
        if timeout_s <= 0:
            raise ValueError("timeout_s must be > 0")
        self.scheduler_address = scheduler_address
        self.n_workers = n_workers
        self.worker_setup = worker_setup
        self.timeout_s = float(timeout_s)
        self.cluster = None
        self.client = None
        self._distributed = distributed
        self._connect()

    def _connect(self) -> None:

        distributed = self._distributed
        try:
            if self.scheduler_address is None:
                import logging

                with children_ignore_sigint():
                    self.cluster = distributed.LocalCluster(
                        n_workers=self.n_workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                        dashboard_address=None,
                        # CRITICAL: a cluster closed after an interrupt logs its workers'
                        # lost heartbeats as errors; a failing batch still reaches us as
                        # its task's exception
                        silence_logs=logging.CRITICAL)
                self.client = distributed.Client(self.cluster, timeout=self.timeout_s)
            else:
                self.client = distributed.Client(self.scheduler_address, timeout=self.timeout_s)
        except ValueError as err:  # a malformed address
            self.close()
            raise InputError(f"--scheduler = {self.scheduler_address!r}: {err}: expected the address of a "
                             "Dask scheduler, e.g. tcp://HOST:8786") from None
        except (OSError, TimeoutError) as err:
            self.close()
            if self.scheduler_address is None:
                raise InputError(f"--executor dask: the LocalCluster did not start ({err})") from None
            raise InputError(f"--scheduler = {self.scheduler_address!r}: no Dask scheduler answered within "
                             f"{self.timeout_s:g} s ({err}): start one (`dask scheduler`) and give its "
                             "address, e.g. tcp://HOST:8786") from None
        if self.worker_setup is not None:
            try:
                self.client.register_plugin(_worker_plugin(self.worker_setup))
            except Exception as err:  # noqa: BLE001 - any failure of a worker's set-up
                self.close()
                raise InputError(f"--arch: a Dask worker could not run the backend's set-up {self.worker_setup.name} "
                                 f"({type(err).__name__}: {err})") from None

    @property
    def workers(self) -> int:
        """Threads of the cluster's workers now (at least 1: workers may join later)."""
        return max(1, sum(self.client.nthreads().values()))

    def describe(self) -> dict[str, Any]:
        info = self.client.scheduler_info()
        return {"executor": "dask", "scheduler": self.scheduler_address or "LocalCluster",
                "scheduler_address": info.get("address"), "dask_workers": len(info.get("workers", {})),
                "workers": self.workers}

    def map_batches(self, fn: Callable[[Any], Any], batches: Iterable[Any],
                    on_progress: Callable[[str, int], None] | None = None) -> Iterator[Any]:
        """(No chunk reports from Dask workers: ``on_progress`` is not called.)"""
        distributed = self._distributed
        # (a scheduler with distributed.scheduler.no-workers-timeout set fails the tasks that
        # wait longer than that with no worker at all; absent from older versions)
        no_worker = getattr(distributed.scheduler, "NoWorkerError", ())
        batches = list(batches)
        futures = [self.client.submit(_run_serialised, fn, b, pure=False) for b in batches]
        try:
            for fut in distributed.as_completed(futures):
                try:
                    result = fut.result()
                except distributed.KilledWorker as err:
                    raise WorkerLostError(f"a Dask worker died while running a batch ({err})") from None
                except no_worker as err:
                    raise WorkerLostError(f"no Dask worker was left to run a batch ({err})") from None
                except CancelledError as err:
                    raise WorkerLostError(f"the Dask scheduler cancelled or lost a batch ({err!r})") from None
                fut.release()
                yield result
        finally:
            # Also on an error or an abandoned iterator: nothing left running for this run.
            self.client.cancel([f for f in futures if not f.done()])

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None

    def __enter__(self) -> DaskExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def check_executor_options(kind: str = "local", workers: int | None = None, scheduler: str | None = None,
                           arch: str = "cpu", scheduler_timeout_s: float = DEFAULT_SCHEDULER_TIMEOUT_S) -> None:
    """The checks of the ``pantosweep run`` options that need no scenario (InputError, named
    by their command-line flags); `make_executor` and `sweep.run.driver.run_sweep` run them."""
    if arch not in ("cpu", "cuda"):
        raise InputError(f"--arch = {arch!r}: expected 'cpu' or 'cuda'")
    if kind not in EXECUTORS:
        raise InputError(f"--executor = {kind!r}: expected 'local' or 'dask'")
    if workers is not None and not workers >= 1:
        raise InputError(f"--workers = {workers}: expected an integer >= 1")
    if scheduler is not None and kind != "dask":
        raise InputError(f"--scheduler = {scheduler!r}: a scheduler address needs --executor dask")
    if scheduler is not None and workers is not None:
        raise InputError(f"--workers = {workers}: with --scheduler the cluster's own workers run the batches "
                         "(--workers sizes a LocalCluster only)")
    if not scheduler_timeout_s > 0:  # NaN too
        raise InputError(f"--scheduler-timeout = {scheduler_timeout_s:g}: expected a number of seconds > 0")


def make_executor(kind: str = "local", workers: int | None = None, scheduler: str | None = None,
                  arch: str = "cpu", backend: str = "taichi",
                  scheduler_timeout_s: float = DEFAULT_SCHEDULER_TIMEOUT_S) -> LocalExecutor | DaskExecutor:
    """The executor of ``--executor kind``: ``local`` (``workers`` processes, default 1) or
    ``dask`` (``scheduler`` address, or a LocalCluster of ``workers`` processes)."""
    check_executor_options(kind, workers, scheduler, arch, scheduler_timeout_s)
    if kind == "local":
        check_arch(backend, arch)
        return LocalExecutor(workers or 1)
    return DaskExecutor(scheduler, workers, worker_setup=worker_setup(backend, arch), timeout_s=scheduler_timeout_s)
