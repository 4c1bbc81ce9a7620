"""The benchmark's statistics on made-up scores (rliable's IQM, intervals, comparisons)."""

from __future__ import annotations

import numpy as np
import pytest

from paddysim.envs.policy_runs import Episode
from paddysim.studies import policy_benchmark as pb

#: Bootstrap samples in these tests (the benchmark's pb.REPS = 2000: the same code, a
#: coarser interval; what is checked holds for any number of samples).
REPS = 300


def _eps(returns: list[float], heights_mm: list[float], end: str = "goal") -> list[Episode]:
    return [
        Episode(seed=i, ret=r, end_reason=end, ridge_height_m=h / 1000.0, run_up_m=0.3)
        for i, (r, h) in enumerate(zip(returns, heights_mm, strict=True))
    ]


def test_oracle_takes_the_better_per_episode() -> None:
    h = [10.0, 60.0, 50.0]
    fwd = pb.scores_of("forward", [_eps([120.0, -70.0, 80.0], h)])
    avoid = pb.scores_of("avoid", [_eps([-10.0, -5.0, -8.0], h, end="aborted")])
    best = pb.oracle(fwd, avoid)
    np.testing.assert_array_equal(best.returns, [[120.0, -5.0, 80.0]])
    assert best.ends == (("goal", "aborted", "goal"),)


def test_runs_must_share_episodes() -> None:
    a = _eps([1.0, 2.0], [10.0, 20.0])
    b = [Episode(seed=9, ret=1.0, end_reason="goal", ridge_height_m=0.01, run_up_m=0.3), *a[1:]]
    with pytest.raises(ValueError, match="different episodes"):
        pb.scores_of("ppo", [a, b])


def test_aggregate_interval_covers_the_point_and_iqm_ignores_outliers() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(100.0, 5.0, size=(3, 60))
    x[0, :3] = -1000.0  # a few disasters pull the mean, not the IQM
    s = pb.Scores("ppo", x, np.full(60, 30.0), (("goal",) * 60,) * 3)
    agg = pb.aggregate(s, np.random.default_rng(1), reps=REPS)
    assert agg["mean_ci"][0] <= agg["mean"] <= agg["mean_ci"][1]
    assert agg["iqm_ci"][0] <= agg["iqm"] <= agg["iqm_ci"][1]
    assert agg["iqm"] == pytest.approx(100.0, abs=2.0) and agg["mean"] < 90.0
    assert agg["runs"] == 3 and len(agg["run_means"]) == 3
    again = pb.aggregate(s, np.random.default_rng(1), reps=REPS)
    assert again == agg  # the same generator seed, the same intervals


def test_compare_paired_gap_and_probability_of_improvement() -> None:
    h = np.linspace(0.0, 70.0, 40)
    fwd_r = np.where(h < 55.0, 120.0, -70.0)
    orc_r = np.where(h < 55.0, 120.0, -10.0)
    learnt_r = np.where(h < 55.0, 120.0, -25.0)  # closes 45 / 60 = 0.75 of the gap
    mk = lambda name, r: pb.Scores(name, np.asarray(r)[None, :], h, (("x",) * 40,))  # noqa: E731
    learnt = pb.Scores("ppo", np.repeat(learnt_r[None, :], 3, axis=0), h, (("x",) * 40,) * 3)
    c = pb.compare(
        learnt,
        mk("forward", fwd_r),
        mk("oracle", orc_r),
        mk("backoff", fwd_r),
        np.random.default_rng(0),
        reps=REPS,
    )
    n_high = int(np.sum(h >= 55.0))
    assert c["minus_forward"] == pytest.approx(45.0 * n_high / 40)
    assert c["gap_closed"] == pytest.approx(0.75)
    lo, hi = c["gap_closed_ci"]
    assert lo <= 0.75 <= hi
    # better on the high episodes, tied elsewhere (ties count one half)
    assert c["p_improve_over_backoff"] == pytest.approx((n_high + 0.5 * (40 - n_high)) / 40)


def test_band_means_and_runs_needed() -> None:
    h = np.array([10.0, 20.0, 50.0, 60.0, 65.0])
    s = pb.Scores("x", np.array([[1.0, 3.0, 5.0, 7.0, 9.0]]), h, (("g",) * 5,))
    bands = pb.band_means(s)
    assert [b["n"] for b in bands] == [2, 1, 2]
    assert bands[0]["mean"] == 2.0 and bands[1]["ci"] == [None, None] and bands[2]["mean"] == 8.0
    assert pb.runs_needed([100.0], half_width=4.0) == 3
    assert pb.runs_needed([100.0, 101.0, 99.0], half_width=4.0) == 3
    assert pb.runs_needed([80.0, 100.0, 120.0], half_width=4.0) == 97  # (1.96 * 20 / 4)^2


def test_probability_of_improvement_is_rliables_definition() -> None:
    from rliable import metrics

    rng = np.random.default_rng(3)
    x = rng.integers(0, 4, size=(3, 25)).astype(float)  # ties happen
    y = rng.integers(0, 4, size=(2, 25)).astype(float)
    assert pb.probability_of_improvement(x, y) == pytest.approx(
        metrics.probability_of_improvement(x, y), abs=1e-12
    )
