"""Shared pytest fixtures."""

from __future__ import annotations

import numpy as np
import pytest

import paddysim  # noqa: F401  (first: sets MUJOCO_GL=egl when headless, before mujoco loads)


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator: every random draw in the tests comes from one of these."""
    return np.random.default_rng(20261213)
