"""The ``info`` of ``paddysim/RidgeCrossing-v0``: ground truth and episode bookkeeping.

Never part of the observation.  The keys are grouped (:data:`INFO_KEYS_BASE` every step and
the reset, :data:`INFO_KEYS_FEATURES` with ``detector_features=True``,
:data:`INFO_KEYS_REWARD` every step, :data:`INFO_KEY_ERROR` a diverged step); the env's
``info_keys`` chooses among them (:func:`check_info_keys`, :func:`select`).  Frame: world
W; units SI (m, m/s, N, rad/s; times in s of control).
"""

from __future__ import annotations

from typing import Any

from paddysim.envs.features import DetectorFeatures
from paddysim.envs.task import EndFlags, EpisodeDraw, RidgeTask
from paddysim.physics.simulator import SimState

#: ``info`` keys of every step (and of the reset, which has no reward terms).
INFO_KEYS_BASE = (
    "t",
    "x_position",
    "y_position",
    "x_velocity",
    "position",
    "quaternion",
    "wheel_speed",
    "ridge_normal_force",
    "ridge_height",
    "run_up",
    "goal_x",
    "t_contact",
    "sim_seed",
    "reached_goal",
    "stranded",
    "aborted",
    "left_tank",
    "timed_out",
    "diverged",
    "end_reason",
)
#: ``info`` keys of the detector features (``detector_features=True`` only).
INFO_KEYS_FEATURES = (
    "collision_detected",
    "t_detection",
    "t_collision_estimate",
    "p_stranded",
    "t_risk",
)
#: ``info`` keys of the reward terms (every step, not the reset).
INFO_KEYS_REWARD = (
    "reward_progress",
    "reward_goal",
    "reward_ctrl",
    "reward_strand",
    "reward_abort",
)
#: ``info`` key of the error message of a diverged step.
INFO_KEY_ERROR = "error"


def available_info_keys(*, detector_features: bool) -> tuple[str, ...]:
    """Every key ``info`` can hold: the state and episode keys, the detector's (with
    ``detector_features``), the reward terms (steps only) and ``error`` (a diverged step
    only)."""
    feats = INFO_KEYS_FEATURES if detector_features else ()
    return (*INFO_KEYS_BASE, *feats, *INFO_KEYS_REWARD, INFO_KEY_ERROR)


def check_info_keys(
    info_keys: tuple[str, ...] | list[str] | None, valid: tuple[str, ...]
) -> tuple[str, ...] | None:
    """The validated ``info_keys`` (None: all), each once in the order given; names not in
    ``valid`` raise ValueError."""
    if info_keys is None:
        return None
    if isinstance(info_keys, str):
        raise ValueError(f"info_keys must be a sequence of key names, got {info_keys!r}")
    keys = tuple(info_keys)
    unknown = [k for k in keys if k not in valid]
    if unknown:
        extra = ""
        if any(k in INFO_KEYS_FEATURES for k in unknown):
            extra = " (the detector keys need detector_features=True)"
        raise ValueError(f"unknown info key(s) {unknown}{extra}; valid: {', '.join(valid)}")
    return tuple(dict.fromkeys(keys))


def episode_info(
    task: RidgeTask,
    state: SimState,
    flags: EndFlags,
    episode: EpisodeDraw,
    features: DetectorFeatures | None,
    terms: dict[str, float] | None,
) -> dict[str, Any]:
    """Every ``info`` key of this step: the simulator's ``state``, the ``task``'s
    bookkeeping, the ``episode``'s draws, the
    end ``flags``, the detector ``features`` (None: off) and the reward ``terms`` (None at
    the reset)."""
    info: dict[str, Any] = {
        "t": task.steps * task.dt,  # s of control in this episode
        "x_position": float(state.pos[0]),  # m, base link, world X
        "y_position": float(state.pos[1]),  # m, world Y
        "x_velocity": float(state.linvel[0]),  # m/s, world X
        "position": state.pos.copy(),  # m, world
        "quaternion": state.quat.copy(),  # (w, x, y, z), world <- base
        "wheel_speed": state.wheel_speed.copy(),  # rad/s, left and right
        "ridge_normal_force": float(state.ridge_normal),  # N
        "ridge_height": episode.ridge_height,  # m
        "run_up": episode.run_up,  # m, robot front to the ridge's near face at reset
        "goal_x": task.goal_x,  # m, world X the robot's rear must pass
        "t_contact": task.t_contact,  # s of control at first ridge contact, or None
        "sim_seed": episode.sim_seed,
        "reached_goal": flags.reached_goal,
        "stranded": flags.stranded,
        "aborted": flags.aborted,
        "left_tank": flags.left_tank,
        "timed_out": flags.timed_out,
        "diverged": flags.diverged,
        "end_reason": flags.end_reason,
    }
    if features is not None:
        info["collision_detected"] = features.t_detection is not None
        info["t_detection"] = features.t_detection  # s of control, decision time, or None
        info["t_collision_estimate"] = features.t_collision_estimate  # s of control, or None
        risk = features.risk
        info["p_stranded"] = risk.p_stranded if risk is not None else None  # newest, or None
        info["t_risk"] = risk.t_risk if risk is not None else None  # s of control, or None
    if terms is not None:
        info.update(terms)
    return info


def select(info: dict[str, Any], keys: tuple[str, ...] | None) -> dict[str, Any]:
    """``info`` restricted to ``keys``, in their order (all of it when None)."""
    if keys is None:
        return info
    return {k: info[k] for k in keys if k in info}
