"""The hand-written back-off: give up when the stranding risk passes the threshold the
reward's own costs set.

At a decision after contact the robot may push on or back off.  Pushing on, it crosses
with probability ``1 - p`` and strands with probability ``p`` (``p`` the online
assessment's p_stranded, a calibrated probability: docs/risk.md); backing off ends the
episode safely.  With the returns still to come of the three outcomes (:class:`BackOffValues`,
from :class:`~paddysim.envs.params.RidgeCrossingParams`' weights and penalties), pushing on is
worth ``(1 - p) V_cross + p V_strand`` against ``V_back``, so backing off pays once

    p > p* = (V_cross - V_back) / (V_cross - V_strand).

With the defaults: V_cross = 100 x 0.515 m + 50 = 101.5 (the base link travels the
robot's 0.365 m, the ridge's 0.10 m and the goal's 0.05 m), V_strand = -100, V_back =
-100 x 0.09 m/s x 2 s - 20 = -38, so p* = 0.69.  The rule is myopic (it does not value
waiting for more evidence) and uses the model's probability as it comes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from paddysim.envs.params import RidgeCrossingParams
from paddysim.physics.params import DRIVE_SPEED_MPS, RidgeParams
from paddysim.physics.scene import ROBOT_FRONT_OFFSET

KEEP, BACK_OFF = 0, 1


@dataclass(frozen=True)
class BackOffValues:
    """Returns still to come at a decision after contact (reward units).

    Attributes:
        cross: pushing on and crossing: the progress to the goal line plus the goal reward.
        strand: pushing on and stranding: the strand cost (the little progress left is
            neglected).
        back_off: backing off now: the reverse drive's negative progress and the abort cost.
    """

    cross: float
    strand: float
    back_off: float

    @property
    def threshold(self) -> float:
        """p* = (cross - back_off) / (cross - strand): back off above it."""
        return (self.cross - self.back_off) / (self.cross - self.strand)


def back_off_values(
    params: RidgeCrossingParams, ridge: RidgeParams, back_off_s: float
) -> BackOffValues:
    """:class:`BackOffValues` of the task ``params`` and the ``ridge`` (its length along
    the path, m), for a back-off of ``back_off_s`` s of full reverse (at the drive speed,
    0.09 m/s [paper])."""
    w = params.progress_reward_weight  # 1/m
    travel = (
        ROBOT_FRONT_OFFSET
        + params.outcome.robot_rear_offset
        + ridge.length_along
        + params.goal_offset_m
    )  # m the base link moves from first contact until the rear passes the goal line
    return BackOffValues(
        cross=w * travel + params.goal_reward,
        strand=-params.strand_penalty,
        back_off=-w * DRIVE_SPEED_MPS * back_off_s - params.abort_penalty,
    )


class RiskThresholdRule:
    """Decision-level rule on ``paddysim/RidgeDecision-v0``'s observation: back off once
    p_stranded (row 0, -1 before the first estimate) exceeds ``threshold``."""

    def __init__(self, threshold: float) -> None:
        if not 0.0 <= threshold <= 1.0:
            raise ValueError(f"threshold must be a probability in [0, 1], got {threshold!r}")
        self.threshold = threshold

    def act(self, obs: Any) -> int:
        """KEEP (0) or BACK_OFF (1) for one decision observation."""
        p = float(np.asarray(obs)[0])
        return BACK_OFF if p > self.threshold else KEEP
