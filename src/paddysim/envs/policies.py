"""Scripted policies on ``paddysim/RidgeCrossing-v0`` and the episode runners the env
scripts share (``experiments/env_random_policy.py``, ``policy_table.py``, ``train_ppo.py``,
``risk_policy.py``, ``reaction_budget.py``, :mod:`paddysim.envs.decision_actions`): full
forward, a back-off after a trigger (the detector's collision flag, the true contact, a
risk level, a clock,
the motor current), one episode's return and end, the returns per height band, and a
policy table's forward runs and back-offs cached per seed.

Actions are the two wheel commands in [-1, 1]; times in s of control.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import paddysim
from paddysim.envs.ridge_crossing import OBS_DETECTOR

Policy = Callable[[np.ndarray, dict[str, Any]], np.ndarray]


FORWARD = np.ones(2)


REVERSE = -np.ones(2)


STOP = np.zeros(2)


FLAG = OBS_DETECTOR.start + 4  # collision flag in the observation (history=1)


BACK_OFF_S = 2.0  # s of full reverse after a trigger: clears a 55-60 mm ridge (docs/env.md)


def back_off_policy(
    trigger: Callable[[np.ndarray, dict[str, Any]], bool], back_off_s: float = BACK_OFF_S
) -> Policy:
    """Forward until ``trigger(obs, info)``, then reverse for ``back_off_s`` s, then stop."""
    state: dict[str, float | None] = {"t0": None}

    def policy(obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        if info["t"] == 0.0:
            state["t0"] = None  # a new episode
        if state["t0"] is None and trigger(obs, info):
            state["t0"] = info["t"]
        t0 = state["t0"]
        if t0 is None:
            return FORWARD
        return REVERSE if info["t"] < t0 + back_off_s - 1e-9 else STOP

    return policy


#: p_stranded level of :func:`risk_back_off` when none was tuned (train_ppo.py's table).
DEFAULT_RISK_THRESHOLD = 0.5


def risk_available() -> bool:
    """True when the paddysim detector profile has a risk model."""
    from detector.profiles import load_profile

    return load_profile("paddysim").risk is not None


def risk_back_off(
    threshold: float = DEFAULT_RISK_THRESHOLD, back_off_s: float = BACK_OFF_S
) -> Policy:
    """Forward; reverse ``back_off_s`` s once ``info["p_stranded"]`` > ``threshold``
    (probability, detector features on); then stop.  ImportError without a risk model."""
    if not risk_available():
        raise ImportError("the paddysim detector profile has no risk model yet")

    def trigger(obs: np.ndarray, info: dict[str, Any]) -> bool:
        p = info["p_stranded"]
        return p is not None and p > threshold

    return back_off_policy(trigger, back_off_s)


def scripted_policies(back_off_s: float = BACK_OFF_S) -> dict[str, Policy]:
    """full forward, always-avoid (privileged contact) and detector-flag back-off."""
    return {
        "forward": lambda obs, info: FORWARD,
        "avoid": back_off_policy(lambda obs, info: info["t_contact"] is not None, back_off_s),
        "detector": back_off_policy(lambda obs, info: bool(obs[FLAG] == 1.0), back_off_s),
    }


def run_episode_info(
    env: gym.Env, policy: Policy, seed: int, height_m: float | None = None
) -> tuple[float, dict[str, Any]]:
    """Return and last ``info`` of one episode (height from the env's range when None)."""
    options = None if height_m is None else {"ridge_height_m": height_m}
    obs, info = env.reset(seed=seed, options=options)
    total = 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        total += float(reward)
        if terminated or truncated:
            return total, info


def run_episode(
    env: gym.Env, policy: Policy, seed: int, height_m: float | None = None
) -> tuple[float, str]:
    """Return and end reason of one episode (height from the env's range when None)."""
    total, info = run_episode_info(env, policy, seed, height_m)
    return total, info["end_reason"]


def summarize(results: list[tuple[float, str]]) -> dict[str, Any]:
    """Mean return, its standard error, the end reasons and the returns of some episodes
    (``run_episode`` results)."""
    r = np.array([x for x, _ in results])
    ends = Counter(e for _, e in results)
    return {
        "mean": float(r.mean()),
        "sem": float(r.std(ddof=1) / np.sqrt(r.size)) if r.size > 1 else 0.0,
        "ends": dict(sorted(ends.items())),
        "returns": r.tolist(),
    }


#: Height bands of the per-band tables, mm: crossable, mixed (the paper's 50 mm), strands.
BANDS_MM = ((0.0, 45.0), (45.0, 55.0), (55.0, 70.0))


def episode_heights_mm(seeds: Sequence[int]) -> np.ndarray:
    """The ridge height (mm) each reset seed draws from the env's default range (a reset
    seed fixes the episode's height whatever the env's other options)."""
    env = gym.make(paddysim.RIDGE_CROSSING_ID, settle_s=0.0)
    heights = np.array([1e3 * env.reset(seed=s)[1]["ridge_height"] for s in seeds])
    env.close()
    return heights


def band_table(returns: dict[str, Sequence[float]], heights_mm: np.ndarray) -> str:
    """Markdown table of the mean return (+- s.e.) per ``BANDS_MM`` band and policy; the
    last band includes its upper edge."""
    head = " | ".join(f"{lo:g}-{hi:g} mm" for lo, hi in BANDS_MM)
    lines = [f"| policy | {head} |", "|---" * (len(BANDS_MM) + 1) + "|"]
    top = BANDS_MM[-1][1]
    masks = [(heights_mm >= lo) & (heights_mm < hi + (hi == top)) for lo, hi in BANDS_MM]
    lines.append("| episodes | " + " | ".join(str(int(m.sum())) for m in masks) + " |")
    for name, r in returns.items():
        ret = np.asarray(r, dtype=float)
        cells = [
            f"{ret[m].mean():.1f} +- {ret[m].std(ddof=1) / np.sqrt(m.sum()):.1f}"
            if m.sum() > 1
            else (f"{ret[m].mean():.1f}" if m.any() else "-")
            for m in masks
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


#: Trigger: (step index k, observation after k steps, info) -> back off now.
Trigger = Callable[[int, np.ndarray, dict[str, Any]], bool]


class Episodes:
    """Forward runs and back-offs of one observation configuration, cached per seed."""

    def __init__(self, **env_kwargs: Any) -> None:
        self.env = gym.make(paddysim.RIDGE_CROSSING_ID, **env_kwargs)
        self._back: dict[tuple[int, int, float], tuple[float, str]] = {}

    def forward(
        self, seed: int, triggers: dict[str, Trigger]
    ) -> tuple[tuple[float, str], dict[str, int | None], dict[str, float]]:
        """Full forward from ``reset(seed)``: (return, end), each trigger's first step
        (None: never) and the episode's height (m) and run-up (m)."""
        obs, info = self.env.reset(seed=seed)
        meta = {"ridge_height": float(info["ridge_height"]), "run_up": float(info["run_up"])}
        first: dict[str, int | None] = dict.fromkeys(triggers)
        pending = dict(triggers)
        total, k = 0.0, 0
        while True:
            for name in list(pending):
                if pending[name](k, obs, info):
                    first[name] = k
                    del pending[name]
            obs, reward, term, trunc, info = self.env.step(FORWARD)
            total += float(reward)
            k += 1
            if term or trunc:
                return (total, str(info["end_reason"])), first, meta

    def back_off(self, seed: int, k: int, back_off_s: float) -> tuple[float, str]:
        """Return and end of forward for k steps, reverse ``back_off_s``, then stop."""
        key = (seed, k, back_off_s)
        if key not in self._back:
            _, info = self.env.reset(seed=seed)
            total, j = 0.0, 0
            t0 = k * self.env.unwrapped.dt
            while True:
                t = float(info["t"])
                if j < k:
                    u = FORWARD
                else:  # the test of env_random_policy.back_off_policy
                    u = REVERSE if t < t0 + back_off_s - 1e-9 else STOP
                _, reward, term, trunc, info = self.env.step(u)
                total += float(reward)
                j += 1
                if term or trunc:
                    break
            self._back[key] = (total, str(info["end_reason"]))
        return self._back[key]


def run_policies(
    episodes: Episodes,
    seeds: list[int],
    policies: dict[str, tuple[Trigger, float]],
    desc: str,
) -> tuple[dict[str, list[dict[str, Any]]], list[dict[str, Any]]]:
    """Each policy (trigger, back-off s) on each seed; plus the forward episodes.

    Returns (per policy a list of {seed, return, end, k}, forward episodes with heights).
    """
    out: dict[str, list[dict[str, Any]]] = {name: [] for name in policies}
    fwd: list[dict[str, Any]] = []
    triggers = {name: trig for name, (trig, _) in policies.items()}
    for seed in tqdm(seeds, desc=desc, mininterval=10.0):
        (ret, end), first, meta = episodes.forward(seed, triggers)
        fwd.append({"seed": seed, "return": ret, "end": end, **meta})
        for name, (_, bo) in policies.items():
            k = first[name]
            r, e = (ret, end) if k is None else episodes.back_off(seed, k, bo)
            out[name].append({"seed": seed, "return": r, "end": e, "k": k})
    return out, fwd


def avoid_trigger(k: int, obs: np.ndarray, info: dict[str, Any]) -> bool:
    """Always-avoid (privileged): the first true ridge contact."""
    return info["t_contact"] is not None


def detector_trigger(k: int, obs: np.ndarray, info: dict[str, Any]) -> bool:
    """The paper rule's latched flag (observation row 14, history 1)."""
    return bool(obs[FLAG] == 1.0)


def risk_trigger(threshold: float) -> Trigger:
    """The newest stranding-risk estimate above ``threshold``."""

    def trigger(k: int, obs: np.ndarray, info: dict[str, Any]) -> bool:
        p = info["p_stranded"]
        return p is not None and p > threshold

    return trigger


def clock_trigger(t_s: float) -> Trigger:
    """The null baseline: back off at a fixed time of control, whatever the sensors say."""

    def trigger(k: int, obs: np.ndarray, info: dict[str, Any]) -> bool:
        return float(info["t"]) >= t_s - 1e-9

    return trigger


def current_trigger(window: int, level_a: float, env_kwargs: dict[str, Any]) -> Trigger:
    """Back off when the mean motor current of both wheels over the last ``window``
    samples exceeds ``level_a`` (A); needs ``proprioception=True`` (history 1)."""
    from paddysim.envs.ridge_crossing import sample_layout

    rows = sample_layout(
        detector_features=bool(env_kwargs.get("detector_features", False)),
        proprioception=True,
    )["wheel_current"]
    recent: list[float] = []

    def trigger(k: int, obs: np.ndarray, info: dict[str, Any]) -> bool:
        if k == 0:
            recent.clear()
        recent.append(float(obs[rows].mean()))
        del recent[:-window]
        return len(recent) == window and float(np.mean(recent)) > level_a

    return trigger
