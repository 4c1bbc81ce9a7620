"""Run a sweep's trials in parallel, resumably, locally or on Dask.

Layout of a sweep directory ``DIR``:

- ``DIR/sweep.json``: the sweep's parameters and its trial list (id, height, seed); a
  resumed sweep must match it exactly (else :class:`SweepMismatch`).
- ``DIR/manifest.csv``: one row per finished trial (see :mod:`paddysim.sweep.manifest`),
  rewritten atomically after every finished trial, in plan order.
- ``DIR/trials/<id>.mcap``: one file per trial, written by the trial function
  (atomically: the runner writes a temporary ``*.part`` file and renames it).

Resuming: a trial is skipped when its manifest row says ``ok`` and its file is complete
(it opens, passes the MCAP CRC checks and holds the trial's full length:
:func:`file_is_complete`); any other trial (missing, failed, file gone, truncated or
corrupt) is run again.  The stale temporary files of an interrupted run (those of its
record, manifest and trial files; no other ``*.part`` file) are removed on start.
Killing a sweep loses only the trials in flight; Ctrl-C stops the workers at once,
records the trials that finished and removes the temporary files of those in flight.

A running sweep holds a lock on its directory (``DIR/.sweep.lock``): a second sweep on
it is refused naming the holder.  A directory that is not empty and holds no sweep is
refused too.

What runs (the trials, their ids, seeds and files) is the sweep's plan,
:mod:`paddysim.sweep.plan`; this module runs it.

Trial functions: ``trial_fn(config, seed, path) -> TrialSummary`` (default: the
simulator's :func:`paddysim.trial.run.simulate_to_file`), with ``config = config_fn(plan)``
(default: a :class:`paddysim.physics.trial_config.TrialConfig` built from the
:class:`~paddysim.sweep.plan.TrialPlan`).  Both must be importable module-level functions
(they are pickled by reference to workers).
Heights are in metres inside, mm in trial ids, the manifest and at the CLI.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import importlib
import json
import multiprocessing
import os
import signal
import socket
import sys
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from tqdm import tqdm

import paddysim
from detector.fileio import PART_SUFFIX, atomic_path, is_part_of, new_directory
from paddysim.engine import installed_version
from paddysim.errors import UsageError
from paddysim.physics.params import (
    MOTOR_OFF_S,
    MOTOR_ON_S,
    TRIAL_DURATION_S,
)
from paddysim.sweep.manifest import ManifestError, ManifestRow, read_manifest, write_manifest
from paddysim.sweep.plan import TRIALS_DIR, SweepSpec, TrialPlan
from paddysim.trial.results import TrialSummary
from paddysim.trial.stamp import output_provenance, physics_fingerprint

#: Version of the ``sweep.json`` layout.
SWEEP_FORMAT = "paddysim-sweep/1"

#: How long to wait for a Dask scheduler to answer, s.
SCHEDULER_CONNECT_TIMEOUT_S = 30.0

SWEEP_FILE = "sweep.json"
MANIFEST_FILE = "manifest.csv"
#: The lock file a running sweep holds (``flock``) in its directory.
LOCK_FILE = ".sweep.lock"
#: How far before a trial's end its file's last message may lie and the file still count
#: as complete on resume, s (one IMU sample at any rate down to 1 Hz).
FULL_LENGTH_TOLERANCE_S = 1.0


class SweepMismatch(UsageError):
    """The output directory holds a sweep made with different parameters."""


class TrialFn(Protocol):
    """A trial function: simulate ``config`` with ``seed``, write the MCAP to ``path``."""

    def __call__(self, config: Any, seed: int, path: Path) -> TrialSummary: ...


@dataclass(frozen=True, kw_only=True)
class TrialTask:
    """What a worker needs to run one trial (picklable).

    Attributes:
        plan: the trial.
        out_dir: the sweep directory, absolute (shared by all workers).
        trial_fn: the trial function.
        config_fn: builds the trial function's config from ``plan``.
    """

    plan: TrialPlan
    out_dir: str
    trial_fn: TrialFn
    config_fn: Callable[[TrialPlan], Any]


@dataclass(frozen=True, kw_only=True)
class SweepResult:
    """Outcome of :func:`run_sweep`.

    Attributes:
        out_dir: the sweep directory.
        rows: the manifest's rows after the run, in plan order.
        skipped: trials already finished before this run (not run again).
        ran: trials run in this run.
        failed: trials whose row says ``failed`` after this run.
        wall_s: wall-clock time of this run, s.
    """

    out_dir: Path
    rows: list[ManifestRow]
    skipped: int
    ran: int
    failed: int
    wall_s: float


# -- default trial and config functions (the simulator, imported lazily) ----------------


def simulate_trial(config: Any, seed: int, path: Path) -> TrialSummary:
    """The default trial function: :func:`paddysim.trial.run.simulate_to_file`."""
    from paddysim.trial.run import simulate_to_file

    return simulate_to_file(config, seed, path)


def runner_config(plan: TrialPlan) -> Any:
    """The default config function: a
    :class:`paddysim.physics.trial_config.TrialConfig` for ``plan``."""
    from paddysim.physics.params import Randomization
    from paddysim.physics.trial_config import TrialConfig

    randomization = Randomization(perturb=plan.perturb, run_up_range=plan.run_up_range_m)
    return TrialConfig.for_duration(
        plan.duration_s,
        height_m=plan.height_m,
        orientation=plan.orientation,
        randomization=randomization,
    )


def plan_as_config(plan: TrialPlan) -> TrialPlan:
    """Config function that passes the plan itself (for trial functions taking a plan)."""
    return plan


#: The default functions' names in sweep records made before paddysim's modules moved into
#: layer packages (the flat ``paddysim.sweep`` module): such a sweep resumes as the same one.
FORMER_CALLABLE_NAMES = {
    f"paddysim.sweep:{name}": f"{__name__}:{name}"
    for name in ("simulate_trial", "runner_config", "plan_as_config")
}


def callable_name(fn: Callable[..., Any]) -> str:
    """``module:qualname`` of a module-level function (recorded in sweep.json)."""
    return f"{fn.__module__}:{fn.__qualname__}"


def current_callable_name(name: str) -> str:
    """``name`` as recorded in sweep.json, with a former module path of a default function
    replaced by its current one."""
    return FORMER_CALLABLE_NAMES.get(name, name)


def resolve_callable(name: str) -> Callable[..., Any]:
    """Import ``module:function``; UsageError when it does not exist."""
    module_name, sep, attr = current_callable_name(name).partition(":")
    if not sep or not module_name or not attr:
        raise UsageError(f"expected MODULE:FUNCTION, got {name!r}")
    try:
        obj: Any = importlib.import_module(module_name)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise UsageError(f"cannot import {name}: {exc}") from None
    if not callable(obj):
        raise UsageError(f"{name} is not callable")
    return obj


# -- one trial (runs in a worker) ---------------------------------------------------------


def _failed_summary(plan: TrialPlan, error: str) -> TrialSummary:
    return TrialSummary(height_mm=plan.height_mm, seed=plan.seed, status="failed", error=error)


def _failed_row(plan: TrialPlan, error: str) -> ManifestRow:
    return ManifestRow(trial_id=plan.trial_id, summary=_failed_summary(plan, error))


def _one_line(text: str) -> str:
    return " ".join(text.split())


def run_trial_task(task: TrialTask) -> ManifestRow:
    """Run one trial; any exception of the trial function becomes a ``failed`` row.

    The row's ``height_mm``, ``seed`` and ``file`` come from the plan (``file`` is empty
    when no file was written), ``wall_s`` is the wall time of the whole task, s.
    """
    plan = task.plan
    path = Path(task.out_dir) / plan.file
    start = time.perf_counter()
    try:
        summary = task.trial_fn(task.config_fn(plan), plan.seed, path)
        if not isinstance(summary, TrialSummary):
            raise TypeError(f"trial function returned {type(summary).__name__}, not TrialSummary")
    except Exception as exc:  # a crashing trial is a failed row, not a crashed sweep
        summary = _failed_summary(plan, f"{type(exc).__name__}: {exc}")
    wall_s = time.perf_counter() - start
    summary = dataclasses.replace(
        summary,
        height_mm=plan.height_mm,
        seed=plan.seed,
        error=_one_line(summary.error),
        file=plan.file if path.is_file() else "",
        wall_s=wall_s,
    )
    if summary.status == "ok" and not summary.file:
        summary = dataclasses.replace(summary, status="failed", error="no file was written")
    return ManifestRow(trial_id=plan.trial_id, summary=summary)


# -- the sweep directory ------------------------------------------------------------------


def _sweep_record(spec: SweepSpec, plans: list[TrialPlan], trial_fn: Any, config_fn: Any) -> dict:
    # "perturb" and "run_up_m" only when set, so the records of nominal sweeps in the
    # paper's layout made before they existed match
    extra: dict[str, Any] = {"perturb": True} if spec.perturb else {}
    if spec.run_up_m is not None:
        extra["run_up_m"] = list(spec.run_up_m)
    return {
        **extra,
        "format": SWEEP_FORMAT,
        "preset": spec.preset,
        "seed": spec.seed,
        "orientation": spec.orientation,
        "duration_s": spec.duration_s,
        # the full schedule's motor-on, motor-off and end times, s: sweeps made before the
        # drive time became 18 s (2-14-18 s) have none and are not resumed with 2-20-24 s
        "schedule_s": [MOTOR_ON_S, MOTOR_OFF_S, TRIAL_DURATION_S],
        "trial_fn": callable_name(trial_fn),
        "config_fn": callable_name(config_fn),
        "trials": [
            {"id": p.trial_id, "height_mm": p.height_mm, "seed": p.seed, "file": p.file}
            for p in plans
        ],
    }


def sweep_record(spec: SweepSpec) -> dict:
    """The sweep record (``sweep.json``, without the version) of ``spec`` run with the
    default trial function: what its trials' results depend on, besides the code."""
    return _sweep_record(spec, spec.plans(), simulate_trial, runner_config)


def _check_same_sweep(path: Path, record: dict) -> None:
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise SweepMismatch(f"cannot read {path}: {exc}") from None
    if not isinstance(old, dict):
        raise SweepMismatch(f"{path} is not a sweep record")
    old.pop("paddysim_version", None)
    _check_same_physics(path, old.pop("provenance", None))
    for key in ("trial_fn", "config_fn"):
        if isinstance(old.get(key), str):
            old[key] = current_callable_name(old[key])
    differing = sorted(k for k in set(record) | set(old) if record.get(k) != old.get(k))
    if differing:
        raise SweepMismatch(
            f"{path.parent} holds a sweep made with different parameters "
            f"({', '.join(differing)} differ: {_differences(record, old)}); "
            "use a new output directory"
        )


def _check_same_physics(path: Path, recorded: object) -> None:
    """Refuse to resume a sweep simulated on other physics (another MuJoCo release, or
    changed model code): one directory holds trials of one physics fingerprint."""
    if not isinstance(recorded, dict) or "physics_fingerprint" not in recorded:
        return  # a sweep.json written before provenance was recorded
    now = physics_fingerprint()
    if recorded["physics_fingerprint"] != now:
        engine = recorded.get("engine", {}) if isinstance(recorded.get("engine"), dict) else {}
        raise SweepMismatch(
            f"{path.parent} was simulated on other physics (fingerprint "
            f"{recorded['physics_fingerprint']}, MuJoCo {engine.get('mujoco', '?')}) than "
            f"this install's ({now}, MuJoCo {installed_version('mujoco')}); "
            "use a new output directory"
        )


def _per_height(record: dict) -> dict[float, int]:
    """Trials per height (mm) of a sweep record's trial list."""
    counts: dict[float, int] = {}
    trials = record.get("trials")
    for t in trials if isinstance(trials, list) else []:
        if isinstance(t, dict) and isinstance(t.get("height_mm"), (int, float)):
            counts[float(t["height_mm"])] = counts.get(float(t["height_mm"]), 0) + 1
    return counts


def _differences(new: dict, old: dict) -> str:
    """What differs between two sweep records, as 'KEY NEW here, OLD there' phrases
    (the trial list as heights and trials per height)."""
    parts = []
    new_h, old_h = _per_height(new), _per_height(old)
    if list(new_h) != list(old_h):
        parts.append(f"heights {_mm(new_h)} mm asked, {_mm(old_h)} mm there")
    elif new_h != old_h:
        parts.append(f"trials per height {_counts(new_h)} asked, {_counts(old_h)} there")
    for key in sorted(set(new) | set(old)):
        if key != "trials" and new.get(key) != old.get(key):
            parts.append(f"{key} {new.get(key)!r} asked, {old.get(key)!r} there")
    if not parts:  # the same heights and counts: the trials' seeds or files differ
        parts.append("the trial seeds or files differ")
    return "; ".join(parts)


def _mm(per_height: dict[float, int]) -> str:
    return ",".join(f"{h:g}" for h in per_height) or "none"


def _counts(per_height: dict[float, int]) -> str:
    return ",".join(f"{h:g}:{n}" for h, n in per_height.items())


def own_temporary_files(out_dir: Path, plans: list[TrialPlan]) -> list[Path]:
    """The temporary files a sweep of ``plans`` may have left in ``out_dir``: those
    :func:`detector.fileio.atomic_path` makes for its record, its manifest and its trial
    files (nothing else ending in ``.part`` is the sweep's)."""
    owned: dict[Path, set[str]] = {out_dir: {SWEEP_FILE, MANIFEST_FILE}}
    for plan in plans:
        file = out_dir / plan.file
        owned.setdefault(file.parent, set()).add(file.name)
    found = []
    for directory, names in owned.items():
        try:
            entries = list(os.scandir(directory))
        except FileNotFoundError:
            continue
        for entry in entries:
            if entry.name.endswith(PART_SUFFIX) and any(is_part_of(entry.name, n) for n in names):
                with contextlib.suppress(OSError):
                    if entry.is_file(follow_symlinks=False):
                        found.append(Path(entry.path))
    return found


def _remove_own_parts(out_dir: Path, plans: list[TrialPlan]) -> int:
    removed = 0
    for path in own_temporary_files(out_dir, plans):
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
            removed += 1
    return removed


class DirectoryLocked(UsageError):
    """Another sweep runs in the output directory."""


@contextlib.contextmanager
def directory_lock(out_dir: Path) -> Iterator[Path]:
    """Hold an exclusive lock on the sweep directory ``out_dir`` (``DIR/.sweep.lock``,
    ``flock``) while the body runs; the lock file names its holder (pid, host, start).

    Raises :class:`DirectoryLocked` naming the holder when another process holds it.  The
    lock file stays (removing it would let two later runs lock two different files); the
    lock itself ends with the process, however it ends.
    """
    path = out_dir / LOCK_FILE
    created = not path.exists()
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise UsageError(f"cannot lock {out_dir}: {exc.strerror}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 512, 0).decode("utf-8", "replace").strip() or "unknown"
            raise DirectoryLocked(
                f"{out_dir} is in use by another sweep ({holder}); wait for it to end "
                "or use another directory"
            ) from None
        stamp = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        text = f"pid {os.getpid()} on {socket.gethostname()} since {stamp}\n".encode()
        former = os.pread(fd, 4096, 0)
        os.ftruncate(fd, 0)
        os.pwrite(fd, text, 0)
        try:
            yield path
        except BaseException:
            with contextlib.suppress(OSError):  # a refused start leaves things as they were
                if created:
                    path.unlink()
                else:
                    os.ftruncate(fd, 0)
                    os.pwrite(fd, former, 0)
            raise
    finally:
        os.close(fd)  # releases the lock


def _is_empty_for_a_sweep(out_dir: Path) -> bool:
    """``out_dir`` holds nothing but what a starting sweep makes (its lock file and an
    empty trials directory)."""
    for entry in out_dir.iterdir():
        if entry.name == LOCK_FILE:
            continue
        if entry.name == TRIALS_DIR and entry.is_dir() and not any(entry.iterdir()):
            continue
        return False
    return True


def _refuse_foreign(out_dir: Path) -> None:
    """Raise SweepMismatch when ``out_dir`` holds no sweep but is not empty."""
    if (out_dir / SWEEP_FILE).exists() or (out_dir / MANIFEST_FILE).exists():
        return
    if not _is_empty_for_a_sweep(out_dir):
        raise SweepMismatch(
            f"{out_dir} is not empty and holds no sweep ({SWEEP_FILE}); use a new or "
            "empty output directory"
        )


def prepare_directory(
    out_dir: Path,
    record: dict,
    stack: contextlib.ExitStack | None = None,
    plans: list[TrialPlan] | None = None,
) -> dict[str, ManifestRow]:
    """Create or check the sweep directory; return the manifest's rows by trial id.

    With ``stack`` the directory's lock (:func:`directory_lock`) is taken first and held
    until ``stack`` closes.  ``plans`` name the trial files whose stale temporary files
    are removed.  Raises UsageError (or SweepMismatch, DirectoryLocked) when the directory
    cannot be written, is in use, is not empty and holds no sweep, or holds a different
    sweep.
    """
    made = contextlib.ExitStack()
    try:
        made.enter_context(new_directory(out_dir / TRIALS_DIR))
    except OSError as exc:
        raise UsageError(f"cannot create output directory {out_dir}: {exc.strerror}") from None
    with made:  # a refusal in _prepare removes the directories just made
        _refuse_foreign(out_dir)
        if stack is not None:
            stack.enter_context(directory_lock(out_dir))
        _prepare(out_dir, record, plans or [])
    manifest_file = out_dir / MANIFEST_FILE
    if not manifest_file.exists():
        return {}
    try:
        return {row.trial_id: row for row in read_manifest(manifest_file)}
    except ManifestError as exc:
        raise UsageError(str(exc)) from None


def _prepare(out_dir: Path, record: dict, plans: list[TrialPlan]) -> None:
    """Check that ``out_dir`` holds no other sweep (nor anything else); clear the sweep's
    own stale temporary files; write sweep.json."""
    sweep_file = out_dir / SWEEP_FILE
    manifest_file = out_dir / MANIFEST_FILE
    if sweep_file.exists():
        _check_same_sweep(sweep_file, record)
    elif manifest_file.exists():
        raise SweepMismatch(
            f"{out_dir} has a {MANIFEST_FILE} but no {SWEEP_FILE}; use a new output directory"
        )
    else:
        _refuse_foreign(out_dir)
    try:
        _remove_own_parts(out_dir, plans)
        with atomic_path(sweep_file) as tmp:
            full = {
                **record,
                "paddysim_version": paddysim.__version__,
                "provenance": output_provenance(),
            }
            tmp.write_text(json.dumps(full, indent=2) + "\n", encoding="utf-8")
    except OSError as exc:
        raise UsageError(f"cannot write to output directory {out_dir}: {exc}") from None


def file_is_complete(path: Path, duration_s: float) -> str:
    """Why the trial file ``path`` of a ``duration_s`` (s) trial is not complete ("": it is).

    Complete: it exists, passes :func:`detector.io.mcap_reader.verify_mcap` (magic,
    footer, chunk and data-section CRCs) and its messages span the trial, to within
    :data:`FULL_LENGTH_TOLERANCE_S`.
    """
    from detector.io import ReadError
    from detector.io.mcap_reader import verify_mcap

    if not path.is_file():
        return "file missing"
    try:
        extent = verify_mcap(path)
    except ReadError as exc:
        return str(exc)
    if extent.end_s < duration_s - FULL_LENGTH_TOLERANCE_S:
        return f"holds {extent.end_s:.2f} s of a {duration_s:g} s trial"
    return ""


def is_finished(row: ManifestRow | None, out_dir: Path, duration_s: float | None = None) -> bool:
    """A trial is finished when its row says ok and its file exists; with ``duration_s``
    (the trial's length, s) the file must also be complete (:func:`file_is_complete`)."""
    if row is None or row.summary.status != "ok" or not row.summary.file:
        return False
    path = out_dir / row.summary.file
    if duration_s is None:
        return path.is_file()
    return not file_is_complete(path, duration_s)


def format_row(row: ManifestRow) -> str:
    """One human-readable line about a finished trial."""
    s = row.summary
    if s.status != "ok":
        return f"{row.trial_id}  FAILED  {s.error}  ({s.wall_s:.1f} s)"
    t_c = "none" if s.t_contact_s is None else f"{s.t_contact_s:.2f} s"
    return (
        f"{row.trial_id}  ok  contact {t_c}  stranded {'yes' if s.stranded else 'no'}  "
        f"cleared {'yes' if s.cleared else 'no'}  ({s.wall_s:.1f} s)"
    )


# -- executors ----------------------------------------------------------------------------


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


def _run_local(tasks: list[TrialTask], workers: int) -> Iterator[ManifestRow]:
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
                    trial_id=task.plan.trial_id, summary=_failed_summary(task.plan, error)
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


def _run_dask(tasks: list[TrialTask], client: Any) -> Iterator[ManifestRow]:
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
                yield _failed_row(task.plan, f"dask task failed: {type(exc).__name__}: {exc}")
    finally:
        client.cancel([f for f, _ in futures.values()])


def run_sweep(
    spec: SweepSpec,
    out_dir: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    trial_fn: TrialFn | None = None,
    config_fn: Callable[[TrialPlan], Any] | None = None,
    progress: bool = True,
) -> SweepResult:
    """Run (or resume) the sweep ``spec`` into ``out_dir``.

    Args:
        spec: what to run.
        out_dir: the sweep directory (created if missing).
        workers: local worker processes (default ``os.cpu_count()``); ignored with
            ``scheduler``.
        scheduler: address of a Dask scheduler (``tcp://host:8786``); the workers must
            see ``out_dir`` at the same absolute path (shared filesystem).
        trial_fn: the trial function (default :func:`simulate_trial`).
        config_fn: builds ``trial_fn``'s config from a plan (default
            :func:`runner_config` for the default trial function, else
            :func:`plan_as_config`).
        progress: show a tqdm progress bar on stderr.

    Raises:
        UsageError: bad options, an unwritable directory, or a different sweep there.
    """
    started = time.perf_counter()
    if trial_fn is None:
        trial_fn = simulate_trial
        config_fn = runner_config if config_fn is None else config_fn
    config_fn = plan_as_config if config_fn is None else config_fn
    workers = (os.cpu_count() or 1) if workers is None else workers
    if workers < 1:
        raise UsageError(f"worker count must be >= 1, got {workers}")
    out = Path(out_dir).absolute()
    plans = spec.plans()
    with contextlib.ExitStack() as stack:
        # Connect first: an unreachable scheduler leaves nothing behind in out_dir.
        client = stack.enter_context(connect_scheduler(scheduler)) if scheduler else None
        result = _run_plans(spec, plans, out, trial_fn, config_fn, workers, client, progress)
    return dataclasses.replace(result, wall_s=time.perf_counter() - started)


def _run_plans(
    spec: SweepSpec,
    plans: list[TrialPlan],
    out: Path,
    trial_fn: TrialFn,
    config_fn: Callable[[TrialPlan], Any],
    workers: int,
    client: Any,
    progress: bool,
) -> SweepResult:
    """The body of :func:`run_sweep` (``client``: a Dask client, or None for local)."""
    with contextlib.ExitStack() as lock:
        return _run_locked(spec, plans, out, trial_fn, config_fn, workers, client, progress, lock)


def _run_locked(
    spec: SweepSpec,
    plans: list[TrialPlan],
    out: Path,
    trial_fn: TrialFn,
    config_fn: Callable[[TrialPlan], Any],
    workers: int,
    client: Any,
    progress: bool,
    lock: contextlib.ExitStack,
) -> SweepResult:
    """:func:`_run_plans` with the directory's lock entered into ``lock``."""
    record = _sweep_record(spec, plans, trial_fn, config_fn)
    rows = prepare_directory(out, record, lock, plans)
    rows = {p.trial_id: rows[p.trial_id] for p in plans if p.trial_id in rows}
    todo = []
    for p in plans:
        row = rows.get(p.trial_id)
        if is_finished(row, out):
            # a full-schedule trial's length depends on its drawn run-up: its row has it
            length = p.duration_s if p.duration_s is not None else row.summary.duration_s
            problem = file_is_complete(out / p.file, length)
            if not problem:
                continue
            tqdm.write(f"{p.trial_id}: {problem}; running it again")
        todo.append(p)
    skipped = len(plans) - len(todo)
    manifest = out / MANIFEST_FILE

    def write() -> None:
        write_manifest(manifest, [rows[p.trial_id] for p in plans if p.trial_id in rows])

    write()
    if skipped:
        tqdm.write(f"{skipped} of {len(plans)} trials already finished in {out}; skipping them")
    tasks = [
        TrialTask(plan=p, out_dir=str(out), trial_fn=trial_fn, config_fn=config_fn) for p in todo
    ]
    ran = 0
    if tasks:
        finished = _run_local(tasks, workers) if client is None else _run_dask(tasks, client)
        with (
            contextlib.closing(finished),
            tqdm(
                total=len(tasks), unit="trial", file=sys.stderr, disable=not progress, leave=False
            ) as bar,
        ):
            try:
                for row in finished:
                    rows[row.trial_id] = row
                    write()
                    ran += 1
                    tqdm.write(format_row(row))
                    bar.update(1)
            except BaseException as exc:  # Ctrl-C, a full disk: keep what finished, no parts
                for row in getattr(exc, "rows", []):  # SweepInterrupted's finished trials
                    rows[row.trial_id] = row
                finished.close()  # stops the workers now
                with contextlib.suppress(OSError):  # the disk may still be full
                    write()
                _remove_own_parts(out, plans)
                raise
    ordered = [rows[p.trial_id] for p in plans if p.trial_id in rows]
    return SweepResult(
        out_dir=out,
        rows=ordered,
        skipped=skipped,
        ran=ran,
        failed=sum(r.summary.status != "ok" for r in ordered),
        wall_s=0.0,  # set by run_sweep
    )
