"""Shared pytest fixtures."""

from __future__ import annotations

import functools
import importlib.abc
import importlib.util
import os
import sys
from collections.abc import Callable, Generator
from types import ModuleType
from typing import Any

# One OpenBLAS thread (unless the caller chose a number), read when numpy loads, so set
# before it; the sweep workers the tests spawn inherit it.  The tests' matrices are 6 x 6
# to a few hundred rows, where OpenBLAS's threads only add their start-up and wait: on the
# 2 shared cores a 6 x 6 scipy.linalg.expm took 3 ms with them and 0.02 ms without, and the
# fast tier 93 s of CPU instead of 79 s.  The results are the same bits either way (traces,
# filter estimates, detections and scores compared by digest; docs/testing.md).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

# isort: off
# paddysim first: it asks OpenBLAS for the kernels the traces are tuned with (read when numpy
# loads) and sets MUJOCO_GL=egl when headless (read when mujoco loads)
import paddysim  # noqa: F401
import numpy as np
import pytest

# isort: on

# -- the test tiers: a test that steps MuJoCo must be marked ``sim`` (docs/testing.md) -----
#
# ``mujoco.mj_step`` is wrapped (when mujoco is first imported, so a run that never loads
# it pays nothing) to note which test steps the physics, in its setup, call or teardown.
# A test that does and is not marked ``sim`` fails with a line saying so, so the fast tier
# (``-m "not sim"``) cannot silently grow MuJoCo runs.  Trials run in worker processes
# (a sweep's spawned pool, a vector env's subprocesses) are not seen: those tests are
# marked by their file.

#: The test whose setup, call or teardown is running (None between tests).
_RUNNING: list[str | None] = [None]
#: The tests that stepped MuJoCo in this process.
_STEPPED: set[str] = set()


def _probe(mujoco: ModuleType) -> None:
    """Wrap ``mujoco.mj_step`` so that each call notes the running test."""
    step: Callable[..., Any] = mujoco.mj_step

    @functools.wraps(step)
    def mj_step(*args: Any, **kwargs: Any) -> Any:
        if _RUNNING[0] is not None:
            _STEPPED.add(_RUNNING[0])
        return step(*args, **kwargs)

    mujoco.mj_step = mj_step


class _MujocoImport(importlib.abc.MetaPathFinder):
    """Finds ``mujoco`` once, and wraps its ``mj_step`` as soon as it has loaded."""

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> Any:
        if name != "mujoco":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None:
            return spec
        exec_module = spec.loader.exec_module

        def exec_and_probe(module: ModuleType) -> None:
            exec_module(module)
            _probe(module)

        spec.loader.exec_module = exec_and_probe  # type: ignore[method-assign]
        return spec


if "mujoco" in sys.modules:
    _probe(sys.modules["mujoco"])
else:
    sys.meta_path.insert(0, _MujocoImport())


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None) -> Generator:
    _RUNNING[0] = item.nodeid
    try:
        return (yield)
    finally:
        _RUNNING[0] = None


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo) -> Generator:
    report = yield
    if (
        call.when == "teardown"
        and report.passed
        and item.nodeid in _STEPPED
        and item.get_closest_marker("sim") is None
    ):
        report.outcome = "failed"
        report.longrepr = (
            f"{item.nodeid} steps MuJoCo (mujoco.mj_step) but is not marked sim: mark it "
            "(@pytest.mark.sim, or pytestmark = pytest.mark.sim for the file; docs/testing.md)"
        )
    return report


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """A ``slow`` test runs MuJoCo for long, so it is a ``sim`` test too: the fast tier
    ``-m "not sim"`` (which replaces the default ``-m "not slow"``) must not pick it up."""
    unmarked = [
        i.nodeid for i in items if i.get_closest_marker("slow") and not i.get_closest_marker("sim")
    ]
    if unmarked:
        raise pytest.UsageError(f"marked slow but not sim: {', '.join(unmarked)}")


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator: every random draw in the tests comes from one of these."""
    return np.random.default_rng(20261213)


def pytest_sessionstart(session: pytest.Session) -> None:
    """First line of every run, quiet or not: the engine the numbers below were made on.

    Also: a suite started in the background of a non-interactive shell (``cmd &``) has
    SIGINT ignored, and every CLI process a test starts would inherit that, so the Ctrl-C
    tests (tests/test_serial.py, tests/test_sweep_lock.py) would wait in vain; Python's
    own handler is put back, which the children's exec resets to the default."""
    import signal

    from paddysim.engine import blas_cores, engine_versions

    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)

    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        engine = ", ".join(f"{k} {v}" for k, v in engine_versions().items())
        cores = ", ".join(f"{k} {v}" for k, v in blas_cores().items()) or "not found"
        reporter.write_line(f"paddysim tests on {engine}; OpenBLAS kernels: {cores}")
