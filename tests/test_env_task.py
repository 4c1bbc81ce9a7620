"""The env's task (``paddysim.envs.task``): episode draws, reward terms and end flags, without
running the simulator."""

from __future__ import annotations

import numpy as np
import pytest

from paddysim.envs.params import RidgeCrossingParams
from paddysim.envs.task import EndFlags, RewardTerms, RidgeTask
from paddysim.physics.params import PAPER_RUN_UP_M, RUN_UP_RANGE_M, SceneParams
from paddysim.physics.runup import RUN_UP_STREAM, draw_run_up, drive_extension_s, uniform_run_up

DT = 0.05


def _task(**kw: object) -> RidgeTask:
    return RidgeTask(RidgeCrossingParams(**kw), SceneParams(), DT)  # type: ignore[arg-type]


def test_draws_come_from_the_env_stream_in_order_height_seed_run_up() -> None:
    """One uniform for the height, one integer for the simulator's seed, one uniform for the
    run-up, in that order, from the env's ``np_random`` (docs/env.md "Seeding")."""
    for seed in range(5):
        draw = _task().draw(np.random.default_rng(seed), None)
        ref = np.random.default_rng(seed)
        assert draw.ridge_height == float(ref.uniform(0.0, 0.070))
        assert draw.sim_seed == int(ref.integers(0, 2**63 - 1))
        assert draw.run_up == float(ref.uniform(*RUN_UP_RANGE_M))


def test_a_degenerate_run_up_range_still_advances_the_stream() -> None:
    """A run-up range of one value gives that value and still takes its draw, so the next
    episode's height is the same whatever the run-up range (``draw_run_up`` of a trial
    seed, by contrast, draws nothing from a degenerate range)."""
    rng_a, rng_b = np.random.default_rng(9), np.random.default_rng(9)
    fixed = _task(run_up_range_m=(0.3, 0.3))
    wide = _task()
    for _ in range(3):
        a, b = fixed.draw(rng_a, None), wide.draw(rng_b, None)
        assert a.run_up == 0.3 and b.run_up != 0.3
        assert (a.ridge_height, a.sim_seed) == (b.ridge_height, b.sim_seed)
    assert draw_run_up((0.3, 0.3), 4) == 0.3


def test_uniform_run_up_is_the_trial_draw_on_the_run_up_stream() -> None:
    for seed in range(20):
        stream = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(RUN_UP_STREAM,)))
        assert uniform_run_up(RUN_UP_RANGE_M, stream) == draw_run_up(RUN_UP_RANGE_M, seed)
    with pytest.raises(ValueError, match="run-up range"):
        uniform_run_up((0.5, 0.2), np.random.default_rng(0))


def test_fixed_values_and_options_take_no_draw_from_the_stream() -> None:
    rng, ref = np.random.default_rng(2), np.random.default_rng(2)
    draw = _task(ridge_height_m=0.04, run_up_m=0.25).draw(rng, None)
    assert (draw.ridge_height, draw.run_up) == (0.04, 0.25)
    assert draw.sim_seed == int(ref.integers(0, 2**63 - 1))
    draw = _task().draw(rng, {"ridge_height_m": 0.01, "run_up_m": 0.6})
    assert (draw.ridge_height, draw.run_up) == (0.01, 0.6)
    assert draw.sim_seed == int(ref.integers(0, 2**63 - 1))


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"height": 0.02}, "unknown reset option"),
        ({"ridge_height_m": 0.2}, r"options\['ridge_height_m'\]"),
        ({"run_up_m": -0.1}, r"options\['run_up_m'\]"),
        ({"run_up_m": float("nan")}, r"options\['run_up_m'\]"),
    ],
)
def test_bad_reset_options_name_the_problem(options: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        _task().draw(np.random.default_rng(0), options)


def test_time_limit_moves_with_the_run_up_unless_switched_off() -> None:
    task = _task(time_limit_s=10.0)
    assert task.episode_steps(PAPER_RUN_UP_M) == 200
    assert task.episode_steps(0.75) == round((10.0 + drive_extension_s(0.75)) / DT) > 200
    assert _task(time_limit_s=10.0, stretch_time_limit=False).episode_steps(0.75) == 200


def test_reward_terms_sum_to_the_reward_and_use_overridden_terms() -> None:
    class Doubled(RewardTerms):
        def __init__(self) -> None:
            self.params = RidgeCrossingParams()

        def progress_reward(self, dx: float) -> float:
            return 2.0 * super().progress_reward(dx)

    u = np.array([0.5, -1.0])
    terms = Doubled().reward_terms(0.01, u, EndFlags(stranded=True))
    assert terms["reward_progress"] == 2.0 * 100.0 * 0.01
    assert terms["reward_ctrl"] == -0.01 * (0.25 + 1.0)
    assert terms["reward_strand"] == -100.0 and terms["reward_goal"] == 0.0
    assert terms["reward_abort"] == 0.0
    timed_out = Doubled().reward_terms(0.0, u, EndFlags(timed_out=True))
    assert timed_out["reward_abort"] == -20.0
    assert Doubled().diverged_terms(u) == {
        "reward_progress": 0.0,
        "reward_goal": 0.0,
        "reward_ctrl": -0.01 * 1.25,
        "reward_strand": 0.0,
        "reward_abort": 0.0,
    }


def test_end_reason_names_the_first_event() -> None:
    assert EndFlags().end_reason == ""
    assert EndFlags(diverged=True, reached_goal=True).end_reason == "diverged"
    assert EndFlags(reached_goal=True, stranded=True).end_reason == "goal"
    assert EndFlags(stranded=True, timed_out=True).end_reason == "stranded"
    assert EndFlags(aborted=True, left_tank=True).end_reason == "aborted"
    assert EndFlags(left_tank=True).end_reason == "left_tank"
    assert EndFlags(timed_out=True).end_reason == "time_limit"
