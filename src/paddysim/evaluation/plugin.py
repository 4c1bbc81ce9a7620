"""A user's own collision detector, loaded from ``MODULE:FACTORY`` and fed a trace.

Contract (``paddysim score DIR --detector MODULE:FACTORY``; README "Scoring your detector
in your CI"): ``FACTORY()`` is called once per trial and returns a fresh detector whose
``push(t, accel, gyro, u_m)`` is called for every sample in time order with

* ``t``: s from the first sample (float),
* ``accel``: specific force, m/s^2, sensor frame X'Y'Z', numpy array of shape (3,),
* ``gyro``: angular rate, rad/s, sensor frame, shape (3,),
* ``u_m``: the motor command (0 off, 1 on, float),

and returns the collisions it decided at this sample: a list (possibly empty; None is
read as empty) of objects or dicts with ``t_collision_s`` (estimated contact time, s).

The scorer stamps each decision itself: its decision time is the time ``t`` of the sample
whose ``push`` returned it.  A detection may carry its own ``t_decision_s`` (s); it must
then be that sample's time within half a sample period, and ``t_collision_s`` must not
be later than the decision (same tolerance): otherwise the run stops (:class:`PluginError`
naming the trial and the sample).  A decision past the end of the trace cannot happen.

Anything the plug-in raises (``SystemExit`` included; ``KeyboardInterrupt`` stays an
interrupt) is a :class:`PluginError` naming the trial; what it prints goes to stderr, so
the scorer's stdout (``--json``) stays valid, up to :data:`OUTPUT_CAP_BYTES` per trial
(the rest is dropped, with one note).  Times must be real numbers (``int`` or
``float``, numpy's included; not ``bool`` nor text).

Limits: a trial's factory call and pushes together may take
:data:`TIME_LIMIT_S` (``score --plugin-time-limit``); past it the run stops with a
:class:`PluginError` naming the trial.  A plug-in that calls ``os._exit`` stops the run
the same way (while it runs, ``os._exit`` raises instead of ending the process, so the
scorer cannot exit 0 with no output); one that kills its process otherwise (a crash, a
signal) in a scoring worker is reported naming the trial (``paddysim.evaluation.runs``).

A ``push`` with a ``wheels`` parameter also gets ``wheels=(speed_left, speed_right,
effort_left, effort_right)`` (rad/s, N m), or ``None`` without wheel channels
(:mod:`paddysim.evaluation.plugin_wheels`).
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import io
import math
import numbers
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping
from typing import Any

from detector.decision import Detection
from detector.trace import ImuTrace
from paddysim.evaluation.plugin_wheels import wheel_keyword

#: ``strength`` of a plug-in's detections (plug-ins report none).
NO_STRENGTH = float("nan")
#: How far a plug-in's own ``t_decision_s`` (and ``t_collision_s`` after it) may lie from
#: the time of the sample whose ``push`` returned it, in sample periods: half a sample.
DECISION_TOLERANCE_SAMPLES = 0.5


#: Longest a plug-in may take on one trial (factory and every push), s.
TIME_LIMIT_S = 120.0
#: Most text a plug-in may print per trial, bytes (UTF-8); the rest is dropped.
OUTPUT_CAP_BYTES = 64 * 1024


class PluginError(ValueError):
    """A plug-in detector that cannot be loaded or that fails on a trial (one line)."""


class _OutOfTime(BaseException):
    """Raised into a plug-in by the trial's timer (a BaseException: a plug-in's own
    ``except Exception`` does not swallow it)."""


class _CalledExit(BaseException):
    """A plug-in called ``os._exit`` (raised instead of ending the process)."""

    def __init__(self, status: int) -> None:
        super().__init__(status)
        self.status = status


class _CappedText(io.TextIOBase):
    """A text stream to ``sink`` that passes at most ``cap`` bytes, then one note."""

    def __init__(self, sink: Any, cap: int) -> None:
        self._sink = sink
        self._left = cap
        self._noted = False

    def writable(self) -> bool:
        return True

    def write(self, text: str) -> int:
        data = text.encode("utf-8", "replace")
        if len(data) <= self._left:
            self._sink.write(text)
            self._left -= len(data)
        elif not self._noted:
            self._sink.write(data[: self._left].decode("utf-8", "ignore"))
            self._sink.write(
                f"\n[paddysim: the plug-in's further output on this trial is dropped "
                f"(over {OUTPUT_CAP_BYTES} bytes)]\n"
            )
            self._left = 0
            self._noted = True
        return len(text)

    def flush(self) -> None:
        self._sink.flush()


@contextlib.contextmanager
def plugin_output(cap: int | None = None) -> Iterator[None]:
    """While user code runs: its ``print`` (stdout) goes to stderr (at most ``cap`` bytes
    when given)."""
    target: Any = sys.stderr if cap is None else _CappedText(sys.stderr, cap)
    with contextlib.redirect_stdout(target):
        yield


@contextlib.contextmanager
def _no_process_exit() -> Iterator[None]:
    """While a plug-in runs, ``os._exit(n)`` raises :class:`_CalledExit`."""
    real = os._exit

    def refuse(status: int) -> None:  # type: ignore[misc]
        raise _CalledExit(status)

    os._exit = refuse  # type: ignore[assignment]
    try:
        yield
    finally:
        os._exit = real


@contextlib.contextmanager
def _time_limit(seconds: float | None) -> Iterator[None]:
    """Raise :class:`_OutOfTime` into the running code after ``seconds`` (SIGALRM; only in
    a process's main thread, where signals are delivered; None: no limit)."""
    usable = (
        seconds is not None
        and hasattr(signal, "setitimer")
        and threading.current_thread() is threading.main_thread()
    )
    if not usable:
        yield
        return

    def alarm(signum: int, frame: Any) -> None:
        raise _OutOfTime

    former = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, former)


def _name(exc: BaseException) -> str:
    """The type of a plug-in's exception (``SystemExit(code)`` with its code)."""
    if isinstance(exc, SystemExit):
        return f"SystemExit({exc.code!r})"
    return type(exc).__name__


def _raised(exc: BaseException) -> str:
    """``TypeName: message`` of a plug-in's exception."""
    return f"{_name(exc)}: {exc}"


def load_factory(spec: str) -> Callable[[], Any]:
    """Import ``FACTORY`` from ``MODULE`` for ``spec = "MODULE:FACTORY"``.

    The module is found on ``sys.path`` with the current directory first, as
    ``python -m`` finds it.  Raises :class:`PluginError` naming the problem.
    """
    module_name, sep, attr = spec.partition(":")
    if not sep or not module_name or not attr:
        raise PluginError(f"--detector {spec!r}: expected MODULE:FACTORY, e.g. mydet:make")
    cwd = os.getcwd()
    if cwd not in sys.path:
        sys.path.insert(0, cwd)
    try:
        with plugin_output():
            module = importlib.import_module(module_name)
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # any import-time failure of user code is the user's to fix
        raise PluginError(
            f"--detector {spec}: cannot import {module_name}: {_raised(exc)}"
        ) from None
    factory = module
    for part in attr.split("."):
        factory = getattr(factory, part, None)
        if factory is None:
            raise PluginError(f"--detector {spec}: module {module_name} has no {attr!r}")
    if not callable(factory):
        raise PluginError(f"--detector {spec}: {attr} is not callable")
    return factory


@functools.cache
def cached_factory(spec: str) -> Callable[[], Any]:
    """:func:`load_factory`, once per process (a scoring worker imports each spec once)."""
    return load_factory(spec)


def _field(item: Any, name: str) -> Any:
    if isinstance(item, Mapping):
        return item.get(name)
    return getattr(item, name, None)


def _time(item: Any, name: str, where: str, *, required: bool) -> float | None:
    """Field ``name`` of a plug-in's detection as a finite time, s (None: not given)."""
    v = _field(item, name)
    if v is None and not required:
        return None
    if isinstance(v, bool) or not isinstance(v, numbers.Real):  # "6.0", True: not times
        raise PluginError(
            f"{where}: a detection has no numeric {name} (got {type(v).__name__} {v!r}; "
            "a time is a real number of s)"
        )
    f = float(v)
    if not math.isfinite(f):
        raise PluginError(f"{where}: a detection has a non-finite {name} ({f})")
    return f


def stamp_detection(item: Any, t: float, dt: float, where: str) -> Detection:
    """A plug-in's detection returned by ``push`` at the sample at ``t`` (s), stamped with
    that time as its decision time (sample period ``dt``, s).

    Raises :class:`PluginError` when the item has no usable ``t_collision_s``, when its own
    ``t_decision_s`` is not ``t`` within half a sample, or when ``t_collision_s`` is later
    than the decision (same tolerance).
    """
    tol = DECISION_TOLERANCE_SAMPLES * dt
    t_collision = _time(item, "t_collision_s", where, required=True)
    assert t_collision is not None
    claimed = _time(item, "t_decision_s", where, required=False)
    if claimed is not None and abs(claimed - t) > tol:
        raise PluginError(
            f"{where}: t_decision_s = {claimed:.3f} s, but push returned it at t = {t:.3f} s "
            f"(the decision time is the sample's, within +-{tol:.3g} s)"
        )
    if t_collision > t + tol:
        raise PluginError(
            f"{where}: t_collision_s = {t_collision:.3f} s is later than the decision at "
            f"t = {t:.3f} s"
        )
    return Detection(t_collision_s=t_collision, t_decision_s=t, strength=NO_STRENGTH)


def _detections_at(found: Any, t: float, dt: float, where: str) -> list[Detection]:
    """What one ``push`` returned, as stamped detections."""
    if found is None:
        return []
    if not isinstance(found, Iterable) or isinstance(found, (str, bytes, Mapping)):
        raise PluginError(f"{where}: push returned {type(found).__name__}, not a list")
    return [stamp_detection(item, t, dt, where) for item in found]


def run_plugin(
    factory: Callable[[], Any],
    trace: ImuTrace,
    *,
    spec: str,
    trial: str,
    time_limit_s: float | None = TIME_LIMIT_S,
) -> tuple[Detection, ...]:
    """Run a fresh ``factory()`` detector over ``trace``; its detections in order, each
    stamped with the time of the sample whose ``push`` returned it (s).

    The plug-in's stdout goes to stderr while it runs (at most :data:`OUTPUT_CAP_BYTES`).
    Raises :class:`PluginError` (with the spec and the trial named) when the factory or
    ``push`` raises anything but ``KeyboardInterrupt`` (``SystemExit`` included), calls
    ``os._exit``, takes longer than ``time_limit_s`` (s, factory and pushes together;
    None: no limit) or returns something unusable.
    """
    where = f"--detector {spec} on trial {trial}"
    if trace.motor is None:
        raise PluginError(f"{where}: the trace has no motor command")
    state = {"t": None}
    try:
        with plugin_output(OUTPUT_CAP_BYTES), _no_process_exit(), _time_limit(time_limit_s):
            return _run(factory, trace, where, state)
    except _OutOfTime:
        at = "in the factory" if state["t"] is None else f"at t = {state['t']:.2f} s"
        raise PluginError(
            f"{where}: over the time limit of {time_limit_s:g} s per trial ({at}; "
            "--plugin-time-limit sets it)"
        ) from None
    except _CalledExit as exc:
        raise PluginError(f"{where}: the plug-in called os._exit({exc.status})") from None


def _run(factory: Callable[[], Any], trace: ImuTrace, where: str, state: dict) -> tuple:
    """The body of :func:`run_plugin` (``state["t"]``: the sample being pushed, s)."""
    dt = trace.dt
    try:
        detector = factory()
    except (KeyboardInterrupt, _OutOfTime, _CalledExit):
        raise
    except BaseException as exc:
        raise PluginError(f"{where}: the factory raised {_raised(exc)}") from None
    push = getattr(detector, "push", None)
    if not callable(push):
        raise PluginError(f"{where}: the factory's object has no push(t, accel, gyro, u_m)")
    out: list[Detection] = []
    extra = wheel_keyword(push, trace)  # {} or {"wheels": ...} per sample
    for k in range(trace.n):
        t = float(trace.t[k])
        state["t"] = t
        try:
            found = push(
                t,
                trace.accel[k].copy(),
                trace.gyro[k].copy(),
                float(trace.motor[k]),
                **extra(k),
            )
            out.extend(_detections_at(found, t, dt, f"{where}, sample {k}"))
        except (KeyboardInterrupt, PluginError, _OutOfTime, _CalledExit):
            raise
        except BaseException as exc:
            raise PluginError(
                f"{where}: push raised {_name(exc)} at t = {t:.2f} s: {exc} (sample {k})"
            ) from None
    return tuple(out)
