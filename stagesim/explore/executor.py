"""Where variants are evaluated: in this process, on local worker processes, or on a Dask cluster.

Every executor runs the same pure function (:func:`stagesim.explore.evaluate.evaluate_values`) on the same
inputs, so the rows do not depend on where they were computed. Workers are spawn-safe: a local worker
receives the base design once (pool initializer) and then only ``(index, values)`` tasks; it ignores
Ctrl-C, which the parent handles (it cancels what has not started and keeps what has finished).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import os
import signal
from typing import Iterable, Iterator

from stagesim.blas import single_blas_thread
from stagesim.design import StageDesign
from stagesim.exceptions import InputError

from stagesim.explore.evaluate import DEFAULT_N_MODES, STATUS_FAILED, evaluate_values, metric_columns

__all__ = ["Executor", "SerialExecutor", "ProcessExecutor", "DaskExecutor", "make_executor", "available_cores"]

Task = tuple[int, dict]


def available_cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


#: Environment of spawned workers: one BLAS thread each. The matrices (~90 x 90) gain nothing from
#: threads, and a busy-waiting BLAS thread per worker halves the throughput on a loaded machine.
_SINGLE_THREAD_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@contextlib.contextmanager
def _environment(values: dict):
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _evaluate_chunk(base: StageDesign, tasks: list[Task], n_modes: int) -> list[tuple[int, dict]]:
    with single_blas_thread():
        return [(i, evaluate_values(base, values, n_modes)) for i, values in tasks]


def _failed_row(reason: str, n_modes: int) -> dict:
    return {"status": STATUS_FAILED, "error": reason, **dict.fromkeys(metric_columns(n_modes))}


class Executor:
    """Evaluates variants of one base design; a context manager (``close`` releases workers)."""

    workers = 1

    def __init__(self, base: StageDesign, n_modes: int = DEFAULT_N_MODES):
        self.base = base
        self.n_modes = n_modes

    def run(self, tasks: Iterable[Task]) -> Iterator[tuple[int, dict]]:
        """Rows ``(index, row)`` of `tasks`, in completion order."""
        raise NotImplementedError

    def map(self, values_list: list[dict]) -> list[dict]:
        """Rows of `values_list`, in order."""
        rows = dict(self.run(list(enumerate(values_list))))
        return [rows[i] for i in range(len(values_list))]

    def cancel(self) -> None:
        """Drop tasks that have not started (after an interrupt)."""

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class SerialExecutor(Executor):
    """In this process, one variant after the other."""

    def run(self, tasks):
        for i, values in tasks:
            with single_blas_thread():
                row = evaluate_values(self.base, values, self.n_modes)
            yield i, row


# ----------------------------------------------------------------------------------- local processes

_WORKER: dict = {}


def _init_worker(base: StageDesign, n_modes: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    _WORKER["base"] = base
    _WORKER["n_modes"] = n_modes


def _worker_chunk(tasks: list[Task]) -> list[tuple[int, dict]]:
    return _evaluate_chunk(_WORKER["base"], tasks, _WORKER["n_modes"])


def _chunks(tasks: list[Task], workers: int) -> list[list[Task]]:
    # Small chunks keep the workers balanced and the progress bar live; not single tasks, whose
    # round trips would cost a few per cent of the ~15 ms of work each.
    size = max(1, min(8, len(tasks) // (4 * workers)))
    return [tasks[k:k + size] for k in range(0, len(tasks), size)]


class ProcessExecutor(Executor):
    """A pool of `workers` spawned local processes (started once, reused for every batch)."""

    def __init__(self, base: StageDesign, n_modes: int = DEFAULT_N_MODES, workers: int = 2):
        super().__init__(base, n_modes)
        self.workers = workers
        self._pool = cf.ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker, initargs=(base, n_modes),
        )
        self._pending: list[cf.Future] = []
        # Start every worker now (one per submitted task), with one BLAS thread in its environment.
        with _environment(_SINGLE_THREAD_ENV):
            futures = [self._pool.submit(_worker_chunk, []) for _ in range(workers)]
        try:
            for f in futures:
                f.result()
        except BaseException:
            self._pool.shutdown(wait=False, cancel_futures=True)
            raise

    def run(self, tasks):
        tasks = list(tasks)
        futures = {self._pool.submit(_worker_chunk, chunk): chunk for chunk in _chunks(tasks, self.workers)}
        self._pending = list(futures)
        for future in cf.as_completed(futures):
            try:
                rows = future.result()
            except cf.CancelledError:
                continue
            except Exception as err:  # noqa: BLE001 - a crashed worker fails its variants, not the sweep
                rows = [(i, _failed_row(f"worker failed: {type(err).__name__}: {err}", self.n_modes))
                        for i, _ in futures[future]]
            yield from rows
        self._pending = []

    def cancel(self):
        for f in self._pending:
            f.cancel()

    def close(self):
        self._pool.shutdown(wait=True, cancel_futures=True)


# ----------------------------------------------------------------------------------- Dask


def _dask_chunk(base: StageDesign, tasks: list[Task], n_modes: int) -> list[tuple[int, dict]]:
    return _evaluate_chunk(base, tasks, n_modes)


class DaskExecutor(Executor):
    """The evaluations on an existing Dask distributed cluster (``--scheduler ADDRESS``).

    Parameters
    ----------
    base : StageDesign
    n_modes : int
    address : str or distributed.Client
        Scheduler address (``tcp://host:8786``) or a connected client (used, not closed).
    """

    def __init__(self, base: StageDesign, n_modes: int = DEFAULT_N_MODES, address=None, timeout: float = 10.0):
        super().__init__(base, n_modes)
        try:
            import distributed
        except ImportError as err:
            raise InputError("--scheduler", "Dask is not installed: pip install 'dask[distributed]'") from err
        if isinstance(address, distributed.Client):
            self._client, self._own = address, False
        else:
            try:
                self._client = distributed.Client(address, timeout=timeout)
            except (OSError, TimeoutError, ValueError) as err:
                raise InputError("--scheduler", f"cannot connect to the Dask scheduler {address!r}: {err}") from err
            self._own = True
        self.workers = max(1, sum(self._client.nthreads().values()))
        self._base_future = self._client.scatter(base, broadcast=True, hash=False)
        self._pending: list = []

    def run(self, tasks):
        import distributed

        tasks = list(tasks)
        futures = {}
        for chunk in _chunks(tasks, self.workers):
            f = self._client.submit(_dask_chunk, self._base_future, chunk, self.n_modes, pure=False)
            futures[f] = chunk
        self._pending = list(futures)
        for future in distributed.as_completed(list(futures)):
            try:
                rows = future.result()
            except distributed.client.FutureCancelledError:
                continue
            except Exception as err:  # noqa: BLE001
                rows = [(i, _failed_row(f"worker failed: {type(err).__name__}: {err}", self.n_modes))
                        for i, _ in futures[future]]
            yield from rows
        self._pending = []

    def cancel(self):
        if self._pending:
            self._client.cancel(self._pending)

    def close(self):
        if self._own:
            self._client.close()


def make_executor(base: StageDesign, n_modes: int = DEFAULT_N_MODES, workers: int | None = None,
                  scheduler=None, n_tasks: int | None = None) -> Executor:
    """The executor for the command-line options: Dask if `scheduler`, else `workers` local processes.

    ``workers=None`` (the default) uses every available core, except for fewer than
    :data:`SERIAL_BELOW` tasks, which run in this process (starting the workers takes about a second).
    """
    if scheduler is not None:
        return DaskExecutor(base, n_modes, scheduler)
    if workers is None:
        workers = available_cores() if (n_tasks is None or n_tasks >= SERIAL_BELOW) else 1
    if workers < 1:
        raise InputError("--workers", f"must be >= 1, got {workers}")
    return SerialExecutor(base, n_modes) if workers == 1 else ProcessExecutor(base, n_modes, workers)


#: Default-parallel sweeps with fewer variants run serially.
SERIAL_BELOW = 24
