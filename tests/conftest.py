"""Shared pytest fixtures."""

from __future__ import annotations

# isort: off
# paddysim first: it asks OpenBLAS for the kernels the traces are tuned with (read when numpy
# loads) and sets MUJOCO_GL=egl when headless (read when mujoco loads)
import paddysim  # noqa: F401
import numpy as np
import pytest

# isort: on


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator: every random draw in the tests comes from one of these."""
    return np.random.default_rng(20261213)


def pytest_sessionstart(session: pytest.Session) -> None:
    """First line of every run, quiet or not: the engine the numbers below were made on."""
    from paddysim.engine import blas_cores, engine_versions

    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        engine = ", ".join(f"{k} {v}" for k, v in engine_versions().items())
        cores = ", ".join(f"{k} {v}" for k, v in blas_cores().items()) or "not found"
        reporter.write_line(f"paddysim tests on {engine}; OpenBLAS kernels: {cores}")
