"""``paddysim/RidgeDecision-v0``: the ridge crossing as the decision a field robot makes.

The low-level env (``paddysim/RidgeCrossing-v0``: two wheel commands every 0.05 s) leaves
a learner to discover that driving is full forward and that the only choice is whether
and when to give up; PPO on it, with or without the wheel channels, never beat full
forward in 1 M env steps (docs/notes/env.md).  This task keeps the same physics, seeds,
rewards and episode ends and changes two things:

* the action, :class:`~paddysim.envs.decision_actions.BackOffMacro`: every ``every`` env
  steps (0.25 s by default) *keep going* (full forward) or *back off* (full reverse for
  ``back_off_s``, then stop until the episode ends); the decision's env rewards are
  summed, so an episode's return is the low-level env's return of the same commands;
* when: decisions are asked from the detected contact on (:class:`DecisionGate`: the
  online assessment's first risk estimate, about 0.3-1 s after the first touch); before
  it the robot drives forward, as every sensible policy does on the run-up, and those
  steps' rewards are paid with the first decision;
* the observation, :class:`DecisionFeatures`: a short vector of what a back-off rule
  reads (:data:`FEATURES`): the online detector's risk row and its age (the time since
  the detector decided there was a contact), its collision flag, the wheel channels
  (encoder speed and motor current, both wheels averaged, over the last 0.25 s and 1 s,
  as a fraction of the no-load speed and of the stall current), pitch and pitch rate,
  and the mission clock (the fraction of the time limit used).  No ground truth.

Every term of the reward is the low-level env's (docs/env.md "Rewards"): nothing is
shaped, so a return here is a return there.  Made by :func:`make_decision_env`, which
``gym.make("paddysim/RidgeDecision-v0", **kwargs)`` calls.
"""

from __future__ import annotations

import copy
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from paddysim.envs.decision_actions import KEEP, BackOffMacro
from paddysim.envs.policies import BACK_OFF_S

FloatArray = NDArray[np.float64]

#: s, the cap of ``risk_age`` (longer than any push before the stranding rule ends it).
MAX_RISK_AGE_S = 10.0


class Feature(NamedTuple):
    """One row of the decision observation: name, meaning, unit and its bounds."""

    name: str
    meaning: str
    unit: str
    low: float
    high: float


#: The decision observation's rows, in order.
FEATURES: tuple[Feature, ...] = (
    Feature(
        "p_stranded",
        "newest stranding risk of the online assessment, -1 before the first",
        "-",
        -1.0,
        1.0,
    ),
    Feature(
        "risk_age",
        "time since the first risk estimate (the detected contact), 0 before",
        "s",
        0.0,
        MAX_RISK_AGE_S,
    ),
    Feature("collision_flag", "the paper's rule has accepted a collision (0 or 1)", "-", 0.0, 1.0),
    Feature(
        "speed_recent",
        "encoder speed, both wheels, mean over 0.25 s / no-load speed",
        "-",
        -2.0,
        2.0,
    ),
    Feature(
        "speed_second", "encoder speed, both wheels, mean over 1 s / no-load speed", "-", -2.0, 2.0
    ),
    Feature(
        "current_recent",
        "motor current, both wheels, mean over 0.25 s / stall current",
        "-",
        -2.0,
        2.0,
    ),
    Feature(
        "current_second",
        "motor current, both wheels, mean over 1 s / stall current",
        "-",
        -2.0,
        2.0,
    ),
    Feature("pitch", "fused pitch, newest sample (> 0 nose down)", "rad", -np.pi, np.pi),
    Feature("pitch_second", "fused pitch, mean over 1 s", "rad", -np.pi, np.pi),
    Feature("pitch_rate_second", "angular rate about Y', mean over 1 s", "rad/s", -35.0, 35.0),
    Feature("mission_used", "fraction of the mission's time limit used", "-", 0.0, 1.0),
)
N_FEATURES = len(FEATURES)
#: The rows read from the wheel channels (absent with ``wheels=False``).
WHEEL_FEATURES = ("speed_recent", "speed_second", "current_recent", "current_second")


def feature_names(*, wheels: bool = True) -> tuple[str, ...]:
    """The observation's rows, in order (without the wheel rows for ``wheels=False``)."""
    return tuple(f.name for f in FEATURES if wheels or f.name not in WHEEL_FEATURES)


#: Samples of the inner env's history the features read: 1 s at 20 Hz.
HISTORY = 20
#: Samples of the "recent" means: 0.25 s, one decision.
RECENT = 5


class DecisionFeatures(gym.ObservationWrapper):
    """The :data:`FEATURES` vector of the inner env's newest 1 s of samples.

    The inner env must be made with ``detector_features=True`` and ``history`` >=
    :data:`HISTORY`; ValueError otherwise.  Without its ``proprioception`` the wheel rows
    (:data:`WHEEL_FEATURES`) are left out (and the risk row is the IMU-only model's).
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        base = env.unwrapped
        p = base.params
        if not (p.detector_features and p.history >= HISTORY):
            raise ValueError(
                f"DecisionFeatures needs detector_features=True and history >= {HISTORY}; "
                f"got {p.detector_features}, {p.history}"
            )
        self.wheels = bool(p.proprioception)
        self.names = feature_names(wheels=self.wheels)
        self._width = sum(base.observation_structure.values())
        self._history = p.history
        newest = base.observation_slices(-1)
        self._cols = {name: s.start - newest["accel"].start for name, s in newest.items()}
        self._no_load = float(base.scene_params.robot.motor.no_load_speed)  # rad/s
        self._stall = float(base.wheel_sensor_params.stall_current)  # A
        keep = np.array([f.name in self.names for f in FEATURES])
        lo = np.array([f.low for f in FEATURES])[keep]
        hi = np.array([f.high for f in FEATURES])[keep]
        self._keep = keep
        self.observation_space = gym.spaces.Box(lo, hi, dtype=np.float64)
        self._lo, self._hi = lo, hi
        self._t_first_risk: float | None = None

    def reset(self, **kwargs: Any) -> tuple[FloatArray, dict[str, Any]]:
        """Reset the inner env and the features' memory (the first risk estimate's time)."""
        self._t_first_risk = None
        return super().reset(**kwargs)

    def observation(self, observation: FloatArray) -> FloatArray:
        """The features of the inner observation (see :data:`FEATURES`)."""
        rows = np.asarray(observation, dtype=np.float64).reshape(self._history, self._width)
        rows = rows[-HISTORY:]
        c = self._cols
        base = self.env.unwrapped
        features = base.observer.features
        risk = features.risk if features is not None else None
        p = risk.p_stranded if risk is not None else None
        t = base.task.steps * base.task.dt
        if self._t_first_risk is None and risk is not None:
            self._t_first_risk = risk.t_risk  # s of control when it was made (None before)
        t_risk = self._t_first_risk
        if self.wheels:
            speed = rows[:, c["wheel_speed"] : c["wheel_speed"] + 2].mean(axis=1) / self._no_load
            current = rows[:, c["wheel_current"] : c["wheel_current"] + 2].mean(axis=1)
            current = current / self._stall
        else:
            speed = current = np.zeros(HISTORY)
        pitch = rows[:, c["pitch"]]
        gyro_y = rows[:, c["gyro"] + 1]
        limit = max(1, base.task.limit_steps)
        out = np.array(
            [
                -1.0 if p is None else p,
                0.0 if t_risk is None else min(MAX_RISK_AGE_S, max(0.0, t - t_risk)),
                rows[-1, c["paper_flag"]],
                speed[-RECENT:].mean(),
                speed.mean(),
                current[-RECENT:].mean(),
                current.mean(),
                pitch[-1],
                pitch.mean(),
                gyro_y.mean(),
                min(1.0, base.task.steps / limit),
            ]
        )
        return np.clip(np.nan_to_num(out[self._keep], nan=0.0), self._lo, self._hi)


def risk_estimate_made(env: gym.Env) -> bool:
    """True once the online assessment of ``env`` (a RidgeCrossing env with detector
    features) has made its first stranding-risk estimate: the detected contact."""
    features = env.unwrapped.observer.features
    risk = features.risk if features is not None else None
    return risk is not None and risk.p_stranded is not None


class DecisionGate(gym.Wrapper):
    """Ask for decisions only once there is something to decide on.

    Before the gate opens (``opens(env)`` is False: by default until the online
    assessment's first risk estimate, i.e. the detected contact) the robot keeps going:
    :meth:`reset` runs *keep going* decisions until the gate opens, and the first
    :meth:`step` adds their rewards (and env steps) to its own, so an episode's return is
    unchanged.  An episode that ends before the gate opens (a crossing the detector never
    noticed, a stranding before the first estimate) ends at that first step whatever
    the action.

    ``pay_run_up=False`` (for training): the first step's reward leaves out the run-up's
    rewards and ``info["run_up_reward"]`` holds them.  They come before any decision, so
    no action changes them: leaving them out changes no policy's value ranking, only
    removes their spread (the run-up's length) from the first decision's return, which
    is the decision that matters most.  Evaluations use the default (full returns).
    """

    def __init__(
        self, env: gym.Env, opens: Any = risk_estimate_made, pay_run_up: bool = True
    ) -> None:
        super().__init__(env)
        self._opens = opens
        self.pay_run_up = pay_run_up
        self._carry = 0.0
        self._carry_steps = 0
        self._ended: tuple[bool, bool, dict[str, Any]] | None = None

    def reset(self, **kwargs: Any) -> tuple[FloatArray, dict[str, Any]]:
        """Reset, then keep going until the gate opens (or the episode ends)."""
        obs, info = self.env.reset(**kwargs)
        self._carry, self._carry_steps, self._ended = 0.0, 0, None
        while not self._opens(self.env):
            obs, reward, terminated, truncated, info = self.env.step(KEEP)
            self._carry += float(reward)
            self._carry_steps += int(info["env_steps"])
            if terminated or truncated:
                self._ended = (terminated, truncated, copy.deepcopy(info))
                break
        return obs, info

    def step(self, action: Any) -> tuple[FloatArray, float, bool, bool, dict[str, Any]]:
        """One decision; the first adds the rewards and env steps run before the gate."""
        carry, steps = self._carry, self._carry_steps
        self._carry, self._carry_steps = 0.0, 0
        if self._ended is not None:  # the episode ended before any decision was asked
            terminated, truncated, info = self._ended
            obs = self.env.unwrapped.observer.observation()
            info = {**info, "env_steps": steps, "run_up_reward": carry}
            return obs, carry if self.pay_run_up else 0.0, terminated, truncated, info
        obs, reward, terminated, truncated, info = self.env.step(action)
        info = {**info, "env_steps": int(info["env_steps"]) + steps, "run_up_reward": carry}
        paid = carry if self.pay_run_up else 0.0
        return obs, float(reward) + paid, terminated, truncated, info


def make_decision_env(
    *,
    every: int = 5,
    back_off_s: float = BACK_OFF_S,
    gate: bool = True,
    wheels: bool = True,
    pay_run_up: bool = True,
    **env_kwargs: Any,
) -> gym.Env:
    """``paddysim/RidgeDecision-v0``: the registered low-level env (``TimeLimit``
    included) with the detector features, the wheel channels and a 1 s history, under
    :class:`BackOffMacro` (``every`` env steps per decision, ``back_off_s`` s of reverse)
    and :class:`DecisionFeatures`, decisions asked from the detected contact on
    (:class:`DecisionGate`; ``gate=False``: from the start); ``wheels=False`` leaves out
    the wheel channels (the IMU-only robot: 7 rows); ``pay_run_up=False`` is the training
    variant of :class:`DecisionGate`.  ``env_kwargs`` go to the
    low-level env (its task keywords: heights, run-ups, penalties, ...)."""
    from paddysim import RIDGE_CROSSING_ID

    fixed = {"detector_features": True, "proprioception": wheels, "history": HISTORY}
    clash = sorted(k for k in fixed if k in env_kwargs and env_kwargs[k] != fixed[k])
    if clash:
        raise ValueError(f"RidgeDecision-v0 fixes {clash} (to {[fixed[k] for k in clash]})")
    inner = gym.make(RIDGE_CROSSING_ID, **{**env_kwargs, **fixed})
    env: gym.Env = BackOffMacro(inner, every=every, back_off_s=back_off_s)
    if gate:
        env = DecisionGate(env, pay_run_up=pay_run_up)
    return DecisionFeatures(env)


def decision_slices(*, wheels: bool = True) -> dict[str, int]:
    """Row of each feature in the decision observation (:func:`feature_names`)."""
    return {name: i for i, name in enumerate(feature_names(wheels=wheels))}
