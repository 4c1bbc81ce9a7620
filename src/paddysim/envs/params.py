"""Task parameters of ``paddysim/RidgeCrossing-v0``: one dataclass, the env's keywords.

Every field of :class:`RidgeCrossingParams` is a keyword of
:class:`~paddysim.envs.ridge_crossing.RidgeCrossingEnv` (and of ``gym.make``); the
field's ``doc`` metadata is its line in the env's argument table, which
:func:`arguments_table` builds, so a parameter is written once.  Sources: [task] a choice
of this environment (reason in docs/env.md); [paper] and [design] as in
:mod:`paddysim.physics.params`; [outcome] :class:`paddysim.trial.outcome.OutcomeParams`.
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field, fields
from typing import Any

from detector.spectral.wavelets import DEFAULT_WAVELET, get_wavelet
from paddysim.physics.params import (
    MAX_RIDGE_HEIGHT_M,
    ORIENTATIONS,
    RUN_UP_RANGE_M,
    Orientation,
    check_run_up_range,
)
from paddysim.physics.render import DEFAULT_HEIGHT, DEFAULT_WIDTH
from paddysim.trial.outcome import OutcomeParams


def _doc(text: str) -> dict[str, str]:
    """Field metadata holding the field's argument-table line."""
    return {"doc": text}


@dataclass(frozen=True, kw_only=True)
class RidgeCrossingParams:
    """Task parameters (the constructor keywords of ``RidgeCrossingEnv``)."""

    # m, fixed height; None: draw from the range [task]
    ridge_height_m: float | None = field(
        metadata=_doc("fixed ridge height, m (None: draw from the range)"), default=None
    )
    # m, uniform draw per reset from the env's np_random: the paper's 0-60 mm plus a margin
    # that strands every seed [paper, task]
    ridge_height_range_m: tuple[float, float] = field(
        metadata=_doc("uniform height range, m (0..0.10)"), default=(0.0, 0.070)
    )
    # m, fixed run-up (front of the robot to the ridge's near face); None: draw it [task]
    run_up_m: float | None = field(
        metadata=_doc("fixed run-up, m (None: draw from the range)"), default=None
    )
    # m, uniform draw per reset (after the height and the simulator's seed), so that the
    # contact time tells the policy nothing; the paper's layout is 0.30 m [design,
    # docs/sweeps.md "Run-up"]
    run_up_range_m: tuple[float, float] = field(
        metadata=_doc("uniform run-up range, m (robot front to the ridge)"),
        default=RUN_UP_RANGE_M,
    )
    # the ridge's 350 mm side across or along the path [design]
    orientation: Orientation = field(metadata=_doc('"across" or "along"'), default="across")
    time_limit_s: float = field(
        metadata=_doc("s of control: the mission's limit, judged, terminal (0.30 m run-up)"),
        default=20.0,
    )  # [task]
    # move each episode's limit by its run-up's extra drive time (paddysim.physics.runup), so that
    # every run-up leaves the same time after contact (a long run-up would otherwise time
    # out mid-crossing, on the ridge, and count as stranded) [task, docs/sweeps.md "Run-up"]
    stretch_time_limit: bool = field(
        metadata=_doc("move the time limit by the run-up's extra drive time"), default=True
    )
    # s of zero commands after the simulator's reset before the first observation: the
    # robot settles in the water and the detector's EKF converges [design: trials settle 2 s]
    settle_s: float = field(
        metadata=_doc("s of zero commands before the first observation"), default=2.0
    )
    goal_offset_m: float = field(
        metadata=_doc("goal line beyond the ridge's far face, m"), default=0.05
    )  # [task]
    # m, half the robot's 240 mm lateral size (the floats): the episode ends when the
    # robot's side reaches the tank's side wall (it scrapes along it from then on) [paper]
    robot_half_width_m: float = field(
        metadata=_doc("half the robot's width (tank-side check), m"), default=0.12
    )
    # 1/m, reward per metre of forward (world X) travel of the base link [task]
    progress_reward_weight: float = field(
        metadata=_doc("reward per metre of forward travel"), default=100.0
    )
    # per step per unit command^2 summed over both wheels [task]
    ctrl_cost_weight: float = field(metadata=_doc("cost per step per unit command^2"), default=0.01)
    goal_reward: float = field(
        metadata=_doc("reward on reaching the goal"), default=50.0
    )  # once [task]
    strand_penalty: float = field(metadata=_doc("cost of stranding"), default=100.0)  # once [task]
    # once, on a safe stop, leaving the tank's side, or a time-out clear of the ridge [task]
    abort_penalty: float = field(
        metadata=_doc("cost of a safe stop, leaving the tank or a time-out clear of the ridge"),
        default=20.0,
    )
    # -, mean wheel command over the stranding window counted as "commanding forward" [task]
    strand_min_command: float = field(
        metadata=_doc("mean command counted as commanding forward"), default=0.5
    )
    # -, |u| at or below this on both wheels counts as stopped [task]
    stop_command: float = field(metadata=_doc("command magnitude counted as stopped"), default=0.05)
    # s stopped (clear of the ridge) that ends the episode [task]
    abort_window_s: float = field(metadata=_doc("s stopped that ends the episode"), default=1.0)
    # append the online detector's features to each sample [task]
    detector_features: bool = field(
        metadata=_doc("append the online detector's features"), default=False
    )
    detector_wavelet: str = field(
        metadata=_doc('"paul", "morlet" or "mexhat"'), default=DEFAULT_WAVELET
    )  # [paper]
    # append both wheels' encoder speed and motor current to each sample, and feed them to
    # the risk row (a real gear-motor driver reads both at almost no cost: docs/model.md
    # "Wheel sensors") [task]
    proprioception: bool = field(
        metadata=_doc("append the wheel encoders' speed and the motor currents"), default=False
    )
    # samples per observation: the last K per-sample vectors, oldest first; one 20 Hz
    # sample says little about a collision (docs/env.md "Observation history") [task]
    history: int = field(
        metadata=_doc("IMU samples per observation (frame stack, oldest first)"), default=1
    )
    # contact threshold, stranding window and progress, rear offset [outcome]
    outcome: OutcomeParams = field(
        metadata=_doc("``OutcomeParams``: contact threshold, stranding window and progress"),
        default_factory=OutcomeParams,
    )

    def __post_init__(self) -> None:
        self._check_heights()
        if self.orientation not in ORIENTATIONS:
            raise ValueError(f"orientation must be 'across' or 'along', got {self.orientation!r}")
        for name in ("time_limit_s", "abort_window_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} must be a finite number > 0 s, got {v!r}")
        for name in (
            "settle_s",
            "goal_offset_m",
            "robot_half_width_m",
            "progress_reward_weight",
            "ctrl_cost_weight",
            "goal_reward",
            "strand_penalty",
            "abort_penalty",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if not (0.0 < self.strand_min_command <= 1.0):
            raise ValueError(
                f"strand_min_command must be in (0, 1], got {self.strand_min_command!r}"
            )
        if not (0.0 <= self.stop_command < self.strand_min_command):
            raise ValueError(
                f"stop_command must be in [0, strand_min_command), got {self.stop_command!r}"
            )
        if isinstance(self.history, bool) or not isinstance(self.history, int) or self.history < 1:
            raise ValueError(f"history must be an integer >= 1, got {self.history!r}")
        if not isinstance(self.outcome, OutcomeParams):
            raise ValueError(f"outcome must be an OutcomeParams, got {type(self.outcome).__name__}")
        get_wavelet(self.detector_wavelet)  # ValueError naming the choices

    def _check_heights(self) -> None:
        h = self.ridge_height_m
        if h is not None and not (0.0 <= h <= MAX_RIDGE_HEIGHT_M):
            raise ValueError(f"ridge_height_m must be in 0..{MAX_RIDGE_HEIGHT_M} m, got {h!r}")
        rng = tuple(self.ridge_height_range_m)
        if len(rng) != 2 or not (0.0 <= rng[0] <= rng[1] <= MAX_RIDGE_HEIGHT_M):
            raise ValueError(
                "ridge_height_range_m must be (low, high) with "
                f"0 <= low <= high <= {MAX_RIDGE_HEIGHT_M} m, got {self.ridge_height_range_m!r}"
            )
        object.__setattr__(self, "ridge_height_range_m", (float(rng[0]), float(rng[1])))
        r = self.run_up_m
        if r is not None and not (math.isfinite(r) and r >= 0.0):
            raise ValueError(f"run_up_m must be a finite number >= 0 m, got {r!r}")
        rng = tuple(self.run_up_range_m)
        if len(rng) != 2:
            raise ValueError(f"run_up_range_m must be (low, high), got {self.run_up_range_m!r}")
        object.__setattr__(self, "run_up_range_m", check_run_up_range(rng))

    @classmethod
    def from_keywords(cls, task: dict[str, Any]) -> RidgeCrossingParams:
        """Build from the env's task keywords; an unknown keyword raises TypeError naming it."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(task) - names)
        if unknown:
            raise TypeError(
                f"RidgeCrossingEnv got unknown keyword argument(s) {unknown}; "
                f"the task keywords are {sorted(names)} plus scene, imu, randomization, "
                "wheel_sensors, render_mode, width, height, camera, info_keys"
            )
        return cls(**task)


#: Keywords of the env that are not task parameters: (name, default, meaning).
OTHER_ARGUMENTS = (
    ("scene", "SceneParams()", "physical scene (its ridge height and orientation are replaced)"),
    ("imu", "ImuParams()", "IMU model (also sets the observation bounds)"),
    ("randomization", "Randomization()", "per-seed randomisation"),
    (
        "wheel_sensors",
        "WheelSensorParams()",
        "wheel encoders and current sensors (also sets the proprioception bounds)",
    ),
    ("render_mode", "None", 'None, "rgb_array", "depth_array" or "human"'),
    ("camera", '"side"', '"side", "chase", "top" or a ``CameraParams``: the rendered view'),
    ("width", str(DEFAULT_WIDTH), "rendered frame width, pixels"),
    ("height", str(DEFAULT_HEIGHT), "rendered frame height, pixels"),
)


def _default_text(f: Any) -> str:
    if f.default is not MISSING:
        return repr(f.default).replace("'", '"')
    return f"{f.default_factory.__name__}()"


def arguments_table() -> str:
    """The env's argument table (Markdown), built from the dataclass fields."""
    rows = [(f.name, _default_text(f), f.metadata["doc"]) for f in fields(RidgeCrossingParams)]
    rows += list(OTHER_ARGUMENTS)
    w0 = max(len("argument"), *(len(r[0]) + 2 for r in rows))
    w1 = max(len("default"), *(len(r[1]) + 2 for r in rows))
    lines = [
        f"| {'argument':<{w0}} | {'default':<{w1}} | meaning |",
        f"|{'-' * (w0 + 2)}|{'-' * (w1 + 2)}|---|",
    ]
    for name, default, doc in rows:
        lines.append(f"| {'`' + name + '`':<{w0}} | {'`' + default + '`':<{w1}} | {doc} |")
    return "\n".join(lines)


def arguments_doc() -> str:
    """The "Arguments" section of ``RidgeCrossingEnv.__doc__``: keywords, the argument
    table (:func:`arguments_table`) and ``info_keys``."""
    return _ARGUMENTS_HEAD + arguments_table() + _ARGUMENTS_TAIL


_ARGUMENTS_HEAD = """\
## Arguments

All keyword-only.  The task keywords are the fields of :class:`~paddysim.envs.params.
RidgeCrossingParams` (units and sources in its field comments); an unknown keyword
raises ``TypeError`` naming it and a bad value ``ValueError`` naming the argument.

"""
_ARGUMENTS_TAIL = """

``info_keys`` (not a task parameter): the ``info`` keys to return, in that order
(default None: all of them).  A lean info such as ``("ridge_height", "end_reason")``
cuts what a vector env pickles and merges per step; observations, rewards and episode
ends do not change.  Unknown keys raise ``ValueError`` (:meth:`available_info_keys`
lists the valid ones)."""
