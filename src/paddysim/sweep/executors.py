"""Where a sweep's trials run: local worker processes (spawned; Ctrl-C stops them at
once) or a Dask cluster; each yields manifest rows as trials finish."""

from __future__ import annotations

import contextlib
import multiprocessing
import signal
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from paddysim.errors import UsageError
from paddysim.sweep.manifest import ManifestRow
from paddysim.sweep.task import TrialTask, failed_row, failed_summary, run_trial_task

#: How long to wait for a Dask scheduler to answer, s.
SCHEDULER_CONNECT_TIMEOUT_S = 30.0


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a sweep; ``rows``: the trials that finished but were not yet
    reported when the workers were stopped."""

    def __init__(self, rows: list[ManifestRow]) -> None:
        super().__init__()
        self.rows = rows


def _ignore_sigint() -> None:
    """Worker initializer: Ctrl-C goes to the coordinator, which stops the workers (a
    worker's own KeyboardInterrupt would print a traceback or run its next trial)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Terminate the pool's processes now (running trials are lost; their temporary
    files are removed by the caller) and shut the pool down without waiting."""
    # no public API stops a running task: the executor's process table is the only way
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for proc in procs:
        with contextlib.suppress(Exception):
            proc.terminate()
    for proc in procs:
        with contextlib.suppress(Exception):
            proc.join(timeout=1.0)
    pool.shutdown(wait=False, cancel_futures=True)


def run_local(tasks: list[TrialTask], workers: int) -> Iterator[ManifestRow]:
    """Run tasks in local processes (spawn); yield rows as trials finish.

    Ctrl-C (KeyboardInterrupt) stops the workers at once and raises
    :class:`SweepInterrupted` with the rows of trials that finished meanwhile; closing
    the generator early (the caller failed) stops them too.
    """
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(tasks)), mp_context=context, initializer=_ignore_sigint
    )
    futures = {}
    reported: set[str] = set()
    stopped = False
    try:
        futures = {pool.submit(run_trial_task, task): task for task in tasks}
        for future in as_completed(futures):
            task = futures[future]
            reported.add(task.plan.trial_id)
            try:
                yield future.result()
            except Exception as exc:  # e.g. BrokenProcessPool: a failed row, retried on resume
                error = f"worker process failed: {type(exc).__name__}: {exc}"
                yield ManifestRow(
                    trial_id=task.plan.trial_id, summary=failed_summary(task.plan, error)
                )
    except KeyboardInterrupt:
        _stop_workers(pool)
        stopped = True
        finished = [
            f.result()
            for f, task in futures.items()
            if task.plan.trial_id not in reported
            and f.done()
            and not f.cancelled()
            and f.exception() is None
        ]
        raise SweepInterrupted(finished) from None
    except GeneratorExit:  # the caller stopped early: do not wait for the queued trials
        _stop_workers(pool)
        stopped = True
        raise
    finally:
        if not stopped:
            pool.shutdown(wait=True, cancel_futures=True)


def connect_scheduler(address: str) -> Any:
    """A ``dask.distributed.Client`` for the scheduler at ``address`` (imported lazily).

    Raises UsageError when dask.distributed is missing or the scheduler cannot be reached
    within ``SCHEDULER_CONNECT_TIMEOUT_S``.
    """
    try:
        from distributed import Client
    except ImportError:
        raise UsageError(
            "a Dask scheduler needs dask.distributed: pip install 'paddysim[cluster]'"
        ) from None
    try:
        return Client(address, timeout=SCHEDULER_CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as exc:
        raise UsageError(f"cannot connect to the Dask scheduler at {address}: {exc}") from None


def run_dask(tasks: list[TrialTask], client: Any) -> Iterator[ManifestRow]:
    """Submit tasks through a Dask ``client``; yield rows as trials finish."""
    from distributed import as_completed as dask_as_completed

    futures = {}
    for task in tasks:
        future = client.submit(run_trial_task, task, pure=False)
        futures[future.key] = (future, task)
    try:
        for future in dask_as_completed([f for f, _ in futures.values()]):
            task = futures[future.key][1]
            try:
                yield future.result()
            except Exception as exc:  # e.g. KilledWorker: a failed row, retried on resume
                yield failed_row(task.plan, f"dask task failed: {type(exc).__name__}: {exc}")
    finally:
        client.cancel([f for f, _ in futures.values()])
