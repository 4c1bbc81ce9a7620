"""Run a sweep's trials in parallel, resumably, locally or on Dask.

Layout of a sweep directory ``DIR``:

- ``DIR/sweep.json``: the sweep's parameters and its trial list (id, height, seed); a
  resumed sweep must match it exactly (else
  :class:`~paddysim.sweep.record.SweepMismatch`; :mod:`paddysim.sweep.record`).
- ``DIR/manifest.csv``: one row per finished trial (see :mod:`paddysim.sweep.manifest`),
  rewritten atomically after every finished trial, in plan order.
- ``DIR/trials/<id>.mcap``: one file per trial, written by the trial function
  (atomically: the runner writes a temporary ``*.part`` file and renames it).

Resuming: a trial is skipped when its manifest row says ``ok`` and its file is complete
(it opens, passes the MCAP CRC checks and holds the trial's full length:
:func:`~paddysim.sweep.directory.file_is_complete`); any other trial (missing, failed,
file gone, truncated or corrupt) is run again.  The stale temporary files of an
interrupted run (those of its record, manifest and trial files; no other ``*.part``
file) are removed on start.
Killing a sweep loses only the trials in flight; Ctrl-C stops the workers at once,
records the trials that finished and removes the temporary files of those in flight.

A running sweep holds a lock on its directory (``DIR/.sweep.lock``): a second sweep on
it is refused naming the holder.  A directory that is not empty and holds no sweep is
refused too.

What runs (the trials, their ids, seeds and files) is the sweep's plan,
:mod:`paddysim.sweep.plan`; this module runs it: the directory, its lock and what is
complete are :mod:`paddysim.sweep.directory`, one trial in a worker
:mod:`paddysim.sweep.task`, the local and Dask workers :mod:`paddysim.sweep.executors`.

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
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from paddysim.errors import UsageError
from paddysim.sweep.directory import (
    MANIFEST_FILE,
    file_is_complete,
    is_finished,
    prepare_directory,
    remove_own_parts,
)
from paddysim.sweep.executors import connect_scheduler, run_dask, run_local
from paddysim.sweep.manifest import ManifestRow, write_manifest
from paddysim.sweep.plan import SweepSpec, TrialPlan
from paddysim.sweep.record import make_record
from paddysim.sweep.task import TrialFn, TrialTask
from paddysim.trial.results import TrialSummary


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


def sweep_record(spec: SweepSpec) -> dict:
    """The sweep record (``sweep.json``, without the version) of ``spec`` run with the
    default trial function: what its trials' results depend on, besides the code."""
    return make_record(spec, spec.plans(), simulate_trial, runner_config)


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
        with contextlib.ExitStack() as lock:
            result = _run_locked(
                spec, plans, out, trial_fn, config_fn, workers, client, progress, lock
            )
    return dataclasses.replace(result, wall_s=time.perf_counter() - started)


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
    """The body of :func:`run_sweep` (``client``: a Dask client, or None for local), with
    the directory's lock entered into ``lock``."""
    record = make_record(spec, plans, trial_fn, config_fn)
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
        finished = run_local(tasks, workers) if client is None else run_dask(tasks, client)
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
                remove_own_parts(out, plans)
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
