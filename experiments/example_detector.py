"""An example plug-in detector for ``paddysim score --detector example_detector:make``.

Copy this file next to your CI job and replace the rule with your own.  The contract
(README, "Scoring your detector in your CI"): ``make()`` returns a fresh detector per
trial; ``push(t, accel, gyro, u_m)`` gets every sample (t in s from the first sample,
accel in m/s^2 and gyro in rad/s as length-3 arrays in the sensor frame X'Y'Z', u_m the
motor command) and returns the collisions decided at that sample, as dicts (or objects)
with ``t_collision_s``; the scorer stamps the decision time (the sample's ``t``), and an
optional ``t_decision_s`` must equal it within half a sample.

The rule here is deliberately simple: once the motor has run for ``settle_s``, the mean
X' specific force over the next ``baseline_s`` is the cruising baseline; a collision is
declared when the moving average over one lobe period (``window_s``) departs from it by
more than ``threshold_mps2`` (deceleration, or the nose riding up: 5 degrees of nose-up
pitch alone moves X' by 0.85 m/s^2), and dated at the start of that window.  One
detection per motor run.

    cd experiments && paddysim score ../out/sweep --detector example_detector:make
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from detector.trace import MOTOR_ON_LEVEL  # u_m above this: the motor is on


@dataclass(frozen=True, kw_only=True)
class ExampleParams:
    """Parameters of the example rule (s, m/s^2)."""

    settle_s: float = 1.5  # s after motor start before the baseline [est: drive lag ~1 s]
    baseline_s: float = 1.5  # s of cruising to average [est: two lobe periods]
    window_s: float = 0.75  # s, one star-wheel lobe period at 10 rpm (paper 2.2)
    threshold_mps2: float = 0.35  # m/s^2 [est: above the lobe ripple of the 0.75 s mean]


class ExampleDetector:
    """Moving-average departure of X' from its cruising baseline (one detection per run)."""

    def __init__(self, params: ExampleParams | None = None) -> None:
        self.p = params or ExampleParams()
        self._t_on: float | None = None
        self._baseline: list[float] = []
        self._window: deque[tuple[float, float]] = deque()
        self._fired = False

    def push(self, t: float, accel: np.ndarray, gyro: np.ndarray, u_m: float) -> list[dict]:
        """Feed one sample (s, m/s^2, rad/s, u_m); the collisions decided now."""
        if u_m <= MOTOR_ON_LEVEL:
            self._t_on, self._baseline, self._fired = None, [], False
            self._window.clear()
            return []
        if self._t_on is None:
            self._t_on = t
        age = t - self._t_on
        ax = float(accel[0])
        if age < self.p.settle_s or self._fired:
            return []
        if age < self.p.settle_s + self.p.baseline_s:
            self._baseline.append(ax)
            return []
        self._window.append((t, ax))
        while self._window[0][0] < t - self.p.window_s:
            self._window.popleft()
        mean = float(np.mean([a for _, a in self._window]))
        if abs(mean - float(np.mean(self._baseline))) > self.p.threshold_mps2:
            self._fired = True
            return [{"t_collision_s": self._window[0][0], "t_decision_s": t}]
        return []


def make() -> ExampleDetector:
    """The factory ``paddysim score --detector example_detector:make`` calls per trial."""
    return ExampleDetector()
