"""Tests of the model identification (detector.estimation.identify)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from detector.estimation.identify import identify, negative_log_likelihood
from detector.estimation.model import ModelParams
from detector.estimation.synthetic import simulate_model

DT = 0.05
# Truth differs from the defaults (the identification's starting point) in every
# fitted field; beta is 0 throughout (no obstacle).
TRUTH = ModelParams(
    tau=0.35,
    b=0.12,
    c=1.3,
    alpha_z=4.0,
    omega_p=2.0 * np.pi * 1.2,
    zeta_p=0.15,
    q_beta=0.0,
    p0_diag=(1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-12),
)
# Stated tolerances (relative) for a 60 s no-obstacle trace with the gyro, motor
# switched every 4 s: tau is the least determined (its effect is a sub-second lag).
TOLERANCE = {"tau": 0.25, "b": 0.15, "c": 0.15, "alpha_z": 0.10, "omega_p": 0.05, "zeta_p": 0.20}


def _no_obstacle_trace(seed: int, n: int = 1200):
    t = DT * np.arange(n)
    u = ((t // 4.0) % 2 == 1).astype(float)
    (sim,) = simulate_model(TRUTH, np.random.default_rng(seed), u=u)
    return sim.trace


@pytest.mark.heavy
def test_identification_recovers_known_parameters() -> None:
    trace = _no_obstacle_trace(4)
    res = identify(trace, use_gyro=True)  # starts from ModelParams() defaults
    assert res.success
    assert res.final_cost < res.initial_cost
    for name, tol in TOLERANCE.items():
        got, want = getattr(res.params, name), getattr(TRUTH, name)
        assert got == pytest.approx(want, rel=tol), (name, got, want)
    assert res.nis_mean == pytest.approx(3.0, rel=0.1)  # m = 3 with the gyro
    # the fields that were not fitted are the initial ones
    assert res.params.q_beta == ModelParams().q_beta


def test_likelihood_is_lower_at_the_truth_than_at_the_defaults() -> None:
    trace = _no_obstacle_trace(5, n=600)
    at_truth, _, n = negative_log_likelihood(TRUTH, [trace], use_gyro=True)
    at_default, _, _ = negative_log_likelihood(
        replace(TRUTH, tau=0.25, c=1.0, omega_p=2.0 * np.pi * 1.33), [trace], use_gyro=True
    )
    assert n == 600 - 20
    assert at_truth < at_default


def test_identify_rejects_bad_input() -> None:
    trace = _no_obstacle_trace(6, n=100)
    with pytest.raises(ValueError, match="cannot fit"):
        identify(trace, fit=("g",))
    with pytest.raises(ValueError, match="motor"):
        identify(replace(trace, motor=None))
    with pytest.raises(ValueError, match="at least one"):
        identify([])
