"""Gymnasium task: drive the float robot across (or away from) a soft ridge of unknown height.

The physics is :class:`paddysim.physics.simulator.Simulator`; this module holds only the task
(observation, reward, episode start and end).  Its parameters are
:class:`paddysim.envs.params.RidgeCrossingParams`, the detector features
:mod:`paddysim.envs.features`, the stranding rule :mod:`paddysim.trial.outcome` and the pictures
:mod:`paddysim.physics.render`.  Frames: world W (REP-103: X along the tank, Y left, Z up) for the
ground truth in ``info``; the IMU's sensor frame X'-Y'-Z' for the observation.  Units SI
(m, s, rad, m/s^2, rad/s, N).
"""

from __future__ import annotations

import math
import os
from collections import deque
from dataclasses import dataclass, replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from paddysim.envs.features import (
    BAND_DB_RANGE,
    N_FEATURES,
    RISK_PROFILE,
    DetectorFeatures,
    feature_bounds,
)
from paddysim.envs.params import MAX_RIDGE_HEIGHT_M, RidgeCrossingParams, arguments_table
from paddysim.errors import SimulationDiverged
from paddysim.physics.imu import ImuParams, ImuSample
from paddysim.physics.params import Randomization, SceneParams
from paddysim.physics.render import DEFAULT_HEIGHT, DEFAULT_WIDTH
from paddysim.physics.runup import drive_extension_s
from paddysim.physics.scene import ROBOT_FRONT_OFFSET
from paddysim.physics.simulator import SimState, Simulator
from paddysim.physics.wheel_sensors import WheelSensorParams, WheelSensorStream
from paddysim.trial.outcome import StrandingWindow

#: The keys of ``reset(options=...)``: this episode's ridge height and run-up, m.
RESET_OPTIONS = ("ridge_height_m", "run_up_m")

FloatArray = NDArray[np.float64]

__all__ = [
    "BAND_DB_RANGE",
    "MAX_RIDGE_HEIGHT_M",
    "N_OBS_DETECTOR",
    "N_OBS_IMU",
    "N_OBS_WHEELS",
    "OBS_ACCEL",
    "OBS_COMMAND",
    "OBS_DETECTOR",
    "OBS_GYRO",
    "OBS_PITCH",
    "OBS_ROLL",
    "RidgeCrossingEnv",
    "RidgeCrossingParams",
    "sample_layout",
]

#: Observation layout of one sample (indices into a per-sample vector; with ``history=K``
#: the observation is K such vectors, oldest first).
OBS_ACCEL = slice(0, 3)  # specific force X'Y'Z', m/s^2
OBS_GYRO = slice(3, 6)  # angular rate X'Y'Z', rad/s
OBS_ROLL = 6  # fused roll, rad
OBS_PITCH = 7  # fused pitch, rad (> 0 nose down)
OBS_COMMAND = slice(8, 10)  # last wheel commands (left, right), -
OBS_DETECTOR = slice(10, 16)  # optional detector features (see the class docstring)
N_OBS_IMU = 10
N_OBS_DETECTOR = N_FEATURES
#: ``proprioception=True``: encoder speed left, right (rad/s), motor current left, right (A),
#: after the detector features when those are on (``sample_layout`` gives the slices).
N_OBS_WHEELS = 4
#: Bounds of the wheel rows: speed +-WHEEL_SPEED_BOUND x the motors' no-load speed, current
#: +-WHEEL_CURRENT_BOUND x the sensor's stall current; readings beyond are clipped (a
#: wheel spun faster than twice its no-load speed, or a current above twice the stall
#: current, does not occur in the simulated trials).
WHEEL_SPEED_BOUND = 2.0
WHEEL_CURRENT_BOUND = 2.0


def sample_layout(*, detector_features: bool, proprioception: bool) -> dict[str, slice]:
    """Where each group of rows sits in one per-sample vector: ``imu`` (rows 0-9: accel,
    gyro, roll, pitch, commands), ``detector`` (6 rows, when on), ``wheel_speed`` and
    ``wheel_current`` (2 rows each, when ``proprioception``), in that order."""
    out = {"imu": slice(0, N_OBS_IMU)}
    k = N_OBS_IMU
    if detector_features:
        out["detector"] = slice(k, k + N_OBS_DETECTOR)
        k += N_OBS_DETECTOR
    if proprioception:
        out["wheel_speed"] = slice(k, k + 2)
        out["wheel_current"] = slice(k + 2, k + 4)
    return out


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

#: m, distance to the side wall at which the robot counts as touching it (its float
#: corners reach the wall first when it is yawed).
WALL_CONTACT_MARGIN_M = 0.005


@dataclass(frozen=True, kw_only=True)
class _Flags:
    """How the current step ends the episode (all False while it runs)."""

    reached_goal: bool = False
    stranded: bool = False
    aborted: bool = False
    left_tank: bool = False
    timed_out: bool = False
    diverged: bool = False

    @property
    def end_reason(self) -> str:
        """One word for info: goal, stranded, aborted, left_tank, time_limit, diverged, ''."""
        if self.diverged:
            return "diverged"
        if self.reached_goal:
            return "goal"
        if self.stranded:
            return "stranded"
        if self.aborted:
            return "aborted"
        if self.left_tank:
            return "left_tank"
        if self.timed_out:
            return "time_limit"
        return ""


def _render_modes() -> list[str]:
    """Render modes this machine supports: rgb_array always, human with a display."""
    has_display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return ["human", "rgb_array"] if has_display else ["rgb_array"]


class RidgeCrossingEnv(gym.Env[FloatArray, FloatArray]):
    r"""Cross a soft underwater ridge, or stay clear of it, with a two-wheeled float robot.

    ## Description

    The paddy-field float robot (paper sec. 2.1: 3.45 kg, two 180 mm star wheels, floats
    at the front and rear) starts a run-up before a ridge of loose glass beads (100 x 350
    mm footprint) under 50 mm of water: drawn per episode from ``run_up_range_m`` (default
    0.10-0.80 m, so that the contact time is no clue; the paper's layout is 0.30 m) or
    fixed by ``run_up_m``.  The ridge height is unknown to the robot: it is
    drawn per episode from ``ridge_height_range_m`` (default 0-70 mm; in the paper's
    trials every crossing succeeds up to 40 mm, 2 of 5 at 50 mm, none at 60 mm) or fixed
    by ``ridge_height_m``.  The robot must reach a goal line beyond the ridge.  It may push
    through, or, on a ridge too high to climb, back off and stop safely: stranding on the
    ridge costs far more than a safe abort.  With ``orientation="across"`` (default) the
    ridge spans the robot's path, so avoiding means stopping; with ``"along"`` the 350 mm
    side lies along the path, centred between the wheels, and the robot may steer around
    it.  In the paper's 600 mm wide tank that leaves 250 mm beside the ridge for the
    240 mm wide robot (10 mm to spare); a wider tank (``scene=SceneParams(tank=
    TankParams(width=1.0))``) makes steering around a practical third strategy.  The
    episode ends when the robot's side reaches the tank's side wall.

    The physics (MuJoCo, buoyancy, drag, elastic-plastic ridge cells, IMU model) is
    :class:`paddysim.physics.simulator.Simulator`; one step is one IMU period, ``dt = 0.05 s``.

    ## Action Space

    ``Box(-1, 1, (2,), float64)``: wheel commands as a fraction of the motors' no-load speed
    (1.35 rad/s); the velocity servos stall at their torque limit.  Values outside
    [-1, 1] are clipped.

    | Num | Action                      | Min | Max | Unit                 |
    |-----|-----------------------------|-----|-----|----------------------|
    | 0   | left wheel speed command    | -1  | 1   | fraction of no-load  |
    | 1   | right wheel speed command   | -1  | 1   | fraction of no-load  |

    ## Observation Space

    What the real robot has: its IMU (WitMotion HWT905, 20 Hz, sensor frame X' forward,
    Y' left, Z' up; noise, bias, band-limit, saturation and quantisation modelled) and the
    commands it sent.  No ground truth: positions, speeds and contact forces are in
    ``info``.  ``Box(low, high, (10 K,), float64)``, or ``(16 K,)`` with
    ``detector_features=True``, plus 4 K with ``proprioception=True``, for ``history=K``
    (default 1): the last K per-sample
    vectors of the table below, oldest first (``obs.reshape(K, -1)[-1]`` is the newest;
    at reset the history holds the settle's samples).  Accel and gyro bounds are the
    sensor's full scale (it saturates there), so every value lies inside the bounds
    without clipping; the detector features are clipped to the bounds listed.

    | Num | Observation                                   | Min     | Max    | Unit  |
    |-----|-----------------------------------------------|---------|--------|-------|
    | 0   | specific force X' (+g on Z' at rest)          | -156.9  | 156.9  | m/s^2 |
    | 1   | specific force Y'                             | -156.9  | 156.9  | m/s^2 |
    | 2   | specific force Z'                             | -156.9  | 156.9  | m/s^2 |
    | 3   | angular rate about X'                         | -34.91  | 34.91  | rad/s |
    | 4   | angular rate about Y'                         | -34.91  | 34.91  | rad/s |
    | 5   | angular rate about Z'                         | -34.91  | 34.91  | rad/s |
    | 6   | fused roll                                    | -pi     | pi     | rad   |
    | 7   | fused pitch (> 0 nose down)                   | -pi/2   | pi/2   | rad   |
    | 8   | last left wheel command (applied, clipped)    | -1      | 1      | -     |
    | 9   | last right wheel command (applied, clipped)   | -1      | 1      | -     |
    | 10  | EKF forward acceleration a_x_hat (*)          | -156.9  | 156.9  | m/s^2 |
    | 11  | EKF collision-force magnitude beta_hat (*)    | -1000   | 1000   | 1/s   |
    | 12  | a_x power, 2-8 s band, latest sample (*, **)  | -60     | 40     | dB    |
    | 13  | beta power, 0-1 s band, latest sample (*, **) | -60     | 40     | dB    |
    | 14  | collision detected by the paper's rule (*)    | 0       | 1      | -     |
    | 15  | stranding risk p_stranded, -1: none yet (*)   | -1      | 1      | -     |
    | +0  | left wheel encoder speed (***)                | -2.7    | 2.7    | rad/s |
    | +1  | right wheel encoder speed (***)               | -2.7    | 2.7    | rad/s |
    | +2  | left motor current (***)                      | -3      | 3      | A     |
    | +3  | right motor current (***)                     | -3      | 3      | A     |

    (*) only with ``detector_features=True``: :class:`detector.detect.OnlineDetector`
    (``detector_wavelet``) fed every sample from the simulator's reset on, with the mean
    wheel command as its motor input u_m.  (**) scale-averaged wavelet power (T&C eq. 24)
    over the detector's sliding window, dB re the window's variance; the newest sample is
    always inside the cone of influence.  -60 dB until the window is long enough for the
    2-8 s band (about 6 s of samples, so available after the default 2 s settle plus about
    4 s).  The flag turns 1 when the rule has accepted a collision (typically 3.5-4.5 s
    after contact: ``online_delay_s`` = 3 s plus the 0.5-1.5 s lag of the 2-8 s peak) and
    stays 1; full forward strands 2.2-2.6 s after contact.  The rule treats every change
    of u_m as a motor edge, so a policy whose commands vary all the time suppresses its
    detections.  Full-scale bounds come from the ``imu`` argument (defaults shown).
    Row 15 (issue 9): the newest estimate of :class:`detector.risk.OnlineRisk` (the
    ``paddysim`` detector profile's risk model), fed the detections of the profile's
    default online method, which decides within about a second of contact; -1 before the
    first estimate, and always -1 when the profile has no risk model.
    ``info["p_stranded"]`` holds the same estimate (None before the first) and
    ``info["t_risk"]`` the time it was made, s of control.
    (***) only with ``proprioception=True`` (issue 18), after the detector features when
    those are on, else after row 9 (``sample_layout`` gives the slices): each wheel's
    quadrature encoder speed (count difference over the sample, 0 at the simulator's reset
    sample) and its motor current, A (:class:`paddysim.physics.wheel_sensors.WheelSensorParams`,
    the ``wheel_sensors`` argument: 12 counts per motor revolution behind a 1000:1 gearbox,
    0.0105 rad/s per count and sample; current = load torque / k_t plus 5 % of the 1.5 A
    stall current of noise), sampled with the IMU: the same readings as the trial's
    ``/joint_states``.  Bounds: +-2 x the motors' no-load speed and +-2 x the stall
    current (defaults shown), clipped there.  With the detector features on, the risk row
    (15) passes the wheel channels to the profile's risk estimator when its ``push``
    takes a ``wheels`` keyword (the plug-in convention); an IMU-only model ignores them.

    ## Rewards

    ``reward = progress_reward + goal_reward - ctrl_cost - strand_cost - abort_cost``,
    each term a method and each in ``info`` under ``reward_<term>`` (costs as negative
    numbers, so the ``reward_*`` values sum to the reward):

    - *progress_reward*: ``progress_reward_weight * dx``, dx the base link's world-X
      travel over the step, m (negative when backing off).
    - *ctrl_cost*: ``ctrl_cost_weight * (u_left^2 + u_right^2)`` of the applied commands.
    - *goal_reward*: ``goal_reward`` once, on reaching the goal line.
    - *strand_cost*: ``strand_penalty`` once, on stranding (terminal) or when the time
      limit finds the robot still touching the ridge.
    - *abort_cost*: ``abort_penalty`` once, on a safe stop, on leaving the tank's side,
      or when the time limit finds the robot clear of the ridge short of the goal.

    Defaults make both strategies meaningful (measured, docs/env.md): crossing earns
    about ``100 * 0.8 m + 50 = 128``; stranding about ``100 * 0.3 m - 100 = -70``;
    driving to the ridge, backing off and stopping about ``100 * 0.1 m - 20 = -10``.

    ## Starting State

    The simulator's reset pose (base link at x = 0.40 m on the bed, wheels at rest) with
    its per-seed randomisation (initial lateral offset and heading, wheel phase, ridge
    strength +-20 %, IMU noise and bias; ``randomization``).  The robot then settles for
    ``settle_s`` with zero commands; the first observation is the last settle sample.
    Seeding: ``reset(seed=s)`` seeds the env's ``np_random``; from it the env draws the
    ridge height (unless fixed), the simulator's seed and the run-up (unless fixed), so one
    seed gives one bit-identical episode.  ``options={"ridge_height_m": h}`` fixes this
    episode's height, ``options={"run_up_m": r}`` its run-up (m).

    ## Episode End

    Termination:

    1. *goal*: the robot's rear (base link x - 0.1825 m) passes the goal line,
       ``goal_offset_m`` beyond the ridge's far face (``info["reached_goal"]``).
    2. *stranded*: the rule of :mod:`paddysim.trial.outcome` (:class:`~paddysim.trial.outcome.
       StrandingWindow`, the same functions as the trial outcome), applied at every
       step: the robot has touched the ridge (normal force above 0.05 N) at some time
       in the episode, and over the last ``strand_window`` (2 s) of control it moved
       forward less than ``strand_progress`` (10 mm), progress being the mean base-link x
       over the window's last ``progress_average`` (0.5 s) minus its mean over the
       first, so a stuck robot rocking on its lobes is not read as moving; and its mean
       wheel command over the window was at least ``strand_min_command`` (it was
       driving forward: the env's counterpart of the trial's motor-on window)
       (``info["stranded"]``).
    3. *aborted*: both commands within ``stop_command`` of zero for ``abort_window_s`` while
       clear of the ridge (``info["aborted"]``): the safe stop.  Doing nothing aborts.
    4. *left_tank*: the robot's footprint (``robot_half_width_m`` x the half length, turned by
       its heading) comes within
       5 mm of the tank's side wall, y = +-width/2 (``info["left_tank"]``): it is scraping
       along the wall.
    5. *diverged*: the simulation failed (:class:`paddysim.errors.SimulationDiverged`);
       ``info["diverged"]`` and ``info["error"]``; the observation repeats the last one
       and the reward is the control cost only.

    Truncation: after ``time_limit_s`` of control (400 steps by default at the paper's
    0.30 m run-up; with ``stretch_time_limit`` each episode's limit moves by its run-up's
    extra drive time, ``(run_up - 0.30 m) / 0.09 m/s``, as a trial's motor-on time does).  If no
    terminal event happened, the robot gets the strand cost when still touching the
    ridge (``info["stranded"]``, a robot left on the ridge) or else the abort cost
    (``info["timed_out"]``).  ``info["end_reason"]`` names the event in one word.

    ## Arguments

    All keyword-only.  The task keywords are the fields of :class:`~paddysim.envs.params.
    RidgeCrossingParams` (units and sources in its field comments); an unknown keyword
    raises ``TypeError`` naming it and a bad value ``ValueError`` naming the argument.

    ARGUMENTS_TABLE

    ``info_keys`` (not a task parameter): the ``info`` keys to return, in that order
    (default None: all of them).  A lean info such as ``("ridge_height", "end_reason")``
    cuts what a vector env pickles and merges per step; observations, rewards and episode
    ends do not change.  Unknown keys raise ``ValueError`` (:meth:`available_info_keys`
    lists the valid ones).

    ## Rendering

    ``render_mode="rgb_array"``: :meth:`render` returns an RGB frame (``height`` x
    ``width`` x 3, uint8) from a side camera that tracks the robot and shows the ridge
    and the water line (:mod:`paddysim.physics.render`; MuJoCo's offscreen renderer, EGL by
    default on a machine without a display).  ``"human"`` (listed in
    ``metadata["render_modes"]`` only when ``DISPLAY`` or ``WAYLAND_DISPLAY`` is set): a
    MuJoCo viewer window, refreshed by each :meth:`render`.  ``metadata["render_fps"]`` is
    the IMU rate (20).  No GL backend: a one-line ``RenderUnavailable`` naming
    ``MUJOCO_GL`` at the first :meth:`render`.

    ## Version History

    - v0: initial version (paddysim 0.1.0); rendering, ``history`` and the outcome's
      stranding rule (window-end means, contact at any time) added in 0.1.0;
      ``proprioception`` (wheel encoders and motor current, off by default: observations
      unchanged) in 0.1.0.
    """

    #: "human" only where a display exists (MuJoCo's viewer exits the process without one)
    metadata = {"render_modes": _render_modes(), "render_fps": 20}  # noqa: RUF012

    def __init__(
        self,
        *,
        scene: SceneParams | None = None,
        imu: ImuParams | None = None,
        randomization: Randomization | None = None,
        wheel_sensors: WheelSensorParams | None = None,
        render_mode: str | None = None,
        width: int = DEFAULT_WIDTH,
        height: int = DEFAULT_HEIGHT,
        info_keys: tuple[str, ...] | list[str] | None = None,
        **task: Any,
    ) -> None:
        if render_mode == "human" and "human" not in self.metadata["render_modes"]:
            raise ValueError(
                "render_mode='human' needs a display (DISPLAY or WAYLAND_DISPLAY is unset); "
                "use 'rgb_array'"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None, 'rgb_array' or 'human', got {render_mode!r}"
            )
        if not (isinstance(width, int) and isinstance(height, int) and width > 0 and height > 0):
            raise ValueError(f"width and height must be positive integers, got {width}x{height}")
        self.params = RidgeCrossingParams.from_keywords(task)
        self.info_keys = self._check_info_keys(info_keys)
        self.render_mode = render_mode
        self.width, self.height = width, height
        self.scene_params = scene if scene is not None else SceneParams()
        self.imu_params = imu if imu is not None else ImuParams()
        self.randomization = randomization if randomization is not None else Randomization()
        self.wheel_sensor_params = (
            wheel_sensors if wheel_sensors is not None else WheelSensorParams()
        )
        self.dt = 1.0 / self.imu_params.rate_hz  # s, one step = one IMU period
        self.metadata = {**self.metadata, "render_fps": round(self.imu_params.rate_hz)}
        p = self.params
        self._whole_steps(p.time_limit_s, "time_limit_s", minimum=1)  # checks the value
        self._settle_steps = self._whole_steps(p.settle_s, "settle_s", minimum=0)
        self._strand_steps = self._whole_steps(p.outcome.strand_window, "strand_window", 1)
        self._abort_steps = self._whole_steps(p.abort_window_s, "abort_window_s", minimum=1)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)
        self._wheel_hi = self._wheel_bounds()
        low, high = self._observation_bounds()
        self.observation_space = spaces.Box(
            np.tile(low, p.history), np.tile(high, p.history), dtype=np.float64
        )
        self._sim: Simulator | None = None
        self._features: DetectorFeatures | None = None
        self._wheels: WheelSensorStream | None = None
        self._renderer: Any = (
            None  # paddysim.physics.render.TrialRenderer, made at the first render()
        )
        self._viewer: Any = None  # mujoco.viewer handle ("human")

    def _check_info_keys(
        self, info_keys: tuple[str, ...] | list[str] | None
    ) -> tuple[str, ...] | None:
        """The validated ``info_keys`` (None: all); unknown names raise ValueError."""
        if info_keys is None:
            return None
        if isinstance(info_keys, str):
            raise ValueError(f"info_keys must be a sequence of key names, got {info_keys!r}")
        keys = tuple(info_keys)
        valid = self.available_info_keys()
        unknown = [k for k in keys if k not in valid]
        if unknown:
            extra = ""
            if any(k in INFO_KEYS_FEATURES for k in unknown):
                extra = " (the detector keys need detector_features=True)"
            raise ValueError(f"unknown info key(s) {unknown}{extra}; valid: {', '.join(valid)}")
        return tuple(dict.fromkeys(keys))  # each once, in the order given

    def available_info_keys(self) -> tuple[str, ...]:
        """Every key ``info`` can hold with these parameters (``info_keys`` chooses among
        them): the state and episode keys, the detector's (``detector_features=True``),
        the reward terms (steps only) and ``error`` (a diverged step only)."""
        feats = INFO_KEYS_FEATURES if self.params.detector_features else ()
        return (*INFO_KEYS_BASE, *feats, *INFO_KEYS_REWARD, INFO_KEY_ERROR)

    # -- spaces --------------------------------------------------------------------

    def _whole_steps(self, seconds: float, name: str, minimum: int) -> int:
        n = round(seconds / self.dt)
        if n < minimum:
            raise ValueError(
                f"{name} = {seconds:g} s is shorter than {minimum} step(s) of {self.dt:g} s"
            )
        return n

    def _observation_bounds(self) -> tuple[FloatArray, FloatArray]:
        """Bounds of one per-sample vector (see the class docstring's table)."""
        ip = self.imu_params
        roll = min(math.pi, ip.angle_full_scale)
        pitch = min(math.pi / 2, ip.angle_full_scale)
        high = [ip.accel_full_scale] * 3 + [ip.gyro_full_scale] * 3 + [roll, pitch, 1.0, 1.0]
        low = [-v for v in high]
        lo, hi = np.array(low, dtype=np.float64), np.array(high, dtype=np.float64)
        if self.params.detector_features:
            f_lo, f_hi = feature_bounds(ip.accel_full_scale)
            lo, hi = np.concatenate([lo, f_lo]), np.concatenate([hi, f_hi])
        if self.params.proprioception:
            w_hi = self._wheel_bounds()
            lo, hi = np.concatenate([lo, -w_hi]), np.concatenate([hi, w_hi])
        return lo, hi

    def _wheel_bounds(self) -> FloatArray:
        """Upper bounds of the 4 wheel rows (speed rad/s, current A; the lower are -these)."""
        v = WHEEL_SPEED_BOUND * self.scene_params.robot.motor.no_load_speed
        i = WHEEL_CURRENT_BOUND * self.wheel_sensor_params.stall_current
        return np.array([v, v, i, i], dtype=np.float64)

    # -- reward terms ----------------------------------------------------------------

    def progress_reward(self, dx: float) -> float:
        """Reward for ``dx`` m of forward (world X) travel of the base link over one step."""
        return self.params.progress_reward_weight * dx

    def control_cost(self, u: FloatArray) -> float:
        """Cost of the applied wheel commands ``u`` (2,), fraction of the no-load speed."""
        u_l, u_r = float(u[0]), float(u[1])
        return self.params.ctrl_cost_weight * (u_l * u_l + u_r * u_r)  # = sum(u^2), bitwise

    def goal_reward(self, reached: bool) -> float:
        """Bonus when the robot's rear passes the goal line this step."""
        return self.params.goal_reward if reached else 0.0

    def strand_cost(self, stranded: bool) -> float:
        """Cost when the robot strands (or is left on the ridge at the time limit)."""
        return self.params.strand_penalty if stranded else 0.0

    def abort_cost(self, aborted: bool) -> float:
        """Cost of ending short of the goal clear of the ridge (stop, tank side, time-out)."""
        return self.params.abort_penalty if aborted else 0.0

    # -- Gymnasium API -------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[FloatArray, dict[str, Any]]:
        """Start an episode: draw the ridge height, the simulator's seed and the run-up,
        settle.

        ``options``: ``{"ridge_height_m": h}`` (m) fixes this episode's height,
        ``{"run_up_m": r}`` (m) its run-up.
        """
        super().reset(seed=seed)
        p = self.params
        unknown = sorted(set(options or {}) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {unknown}; the options are {list(RESET_OPTIONS)}"
            )
        height = self._episode_height(options)
        sim_seed = int(self.np_random.integers(0, 2**63 - 1))
        run_up = self._episode_run_up(options)
        sim = self._simulator(height, run_up)
        self._height = height
        self._run_up = run_up
        limit = p.time_limit_s + (drive_extension_s(run_up) if p.stretch_time_limit else 0.0)
        self._episode_steps = max(1, round(limit / self.dt))
        self._sim_seed = sim_seed
        self._goal_x = sim.scene.ridge.x_far + p.goal_offset_m  # m, world X of the goal line
        t0 = self._settle_steps * self.dt  # s since the simulator's reset: episode t = 0
        self._features = (
            DetectorFeatures(
                self.dt,
                p.detector_wavelet,
                self.imu_params.accel_full_scale,
                t0,
                risk_profile=self._risk_profile(),
                wheels=p.proprioception,
            )
            if p.detector_features
            else None
        )
        self._wheels = (
            WheelSensorStream(
                self.wheel_sensor_params, self.scene_params.robot.motor, self.dt, sim_seed
            )
            if p.proprioception
            else None
        )
        self._frames: deque[FloatArray] = deque(maxlen=p.history)
        zero = np.zeros(2)
        sample = sim.reset(sim_seed)
        self._push_sample(sample, zero)
        for _ in range(self._settle_steps):
            sample = sim.step(0.0, 0.0)
            self._push_sample(sample, zero)
        self._steps = 0
        self._ended = False
        self._stopped_steps = 0
        self._t_contact: float | None = None
        state = sim.state()
        self._x_prev = float(state.pos[0])
        self._strand = StrandingWindow(self.dt, p.outcome)
        self._strand.clear(0.0, self._x_prev)
        self._u_hist: deque[float] = deque(maxlen=self._strand_steps)
        self._last_obs = self._observation()
        return self._last_obs.copy(), self._info(state, _Flags(), None)

    def step(self, action: FloatArray) -> tuple[FloatArray, float, bool, bool, dict[str, Any]]:
        """Apply wheel commands for one IMU period (0.05 s); see the class docstring.

        Raises RuntimeError before :meth:`reset` and after the episode ended (a step that
        returned ``terminated`` or ``truncated``): the episode's rewards are all paid, and
        a step past the end would pay the goal or stranding terms again.
        """
        if self._sim is None:
            raise RuntimeError("call reset() before step()")
        if self._ended:
            raise RuntimeError(
                "the episode has ended (a step returned terminated or truncated); "
                "call reset() before step()"
            )
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be 2 finite wheel commands, got {action!r}")
        u = np.clip(a, -1.0, 1.0)
        try:
            sample = self._sim.step(float(u[0]), float(u[1]))
        except SimulationDiverged as exc:
            return self._diverged(u, str(exc))
        self._steps += 1
        self._push_sample(sample, u)
        state = self._sim.state()
        x = float(state.pos[0])
        dx = x - self._x_prev
        self._x_prev = x
        flags, touching = self._end_flags(state, u)
        terminated = flags.reached_goal or flags.stranded or flags.aborted or flags.left_tank
        truncated = not terminated and self._steps >= self._episode_steps
        if truncated:  # left on the ridge, the robot is stranded whatever it commands
            flags = replace(flags, stranded=touching, timed_out=not touching)
        terms = {
            "reward_progress": self.progress_reward(dx),
            "reward_goal": self.goal_reward(flags.reached_goal),
            "reward_ctrl": -self.control_cost(u),
            "reward_strand": -self.strand_cost(flags.stranded),
            "reward_abort": -self.abort_cost(flags.aborted or flags.left_tank or flags.timed_out),
        }
        reward = float(sum(terms.values()))
        self._ended = terminated or truncated
        self._last_obs = self._observation()
        info = self._info(state, flags, terms)
        if self.render_mode == "human":
            self.render()
        return self._last_obs.copy(), reward, terminated, truncated, info

    def __deepcopy__(self, memo: dict[int, Any]) -> RidgeCrossingEnv:
        """Refused: see :meth:`__reduce_ex__`."""
        raise TypeError(_NOT_COPYABLE)

    def __reduce_ex__(self, protocol: Any) -> Any:
        """Refused (copy.copy, copy.deepcopy and pickle): a copy of the simulator does not
        keep its internal links (the hydrodynamics' view of MuJoCo's rotation matrices,
        the divergence check's data), so a copy's physics would differ from the
        original's from its second step.  Make a new env instead (the same constructor
        arguments, ``reset(seed=...)``); vector envs pickle env factories, not envs."""
        raise TypeError(_NOT_COPYABLE)

    def render(self) -> NDArray[np.uint8] | None:
        """The current frame (``rgb_array``) or a refreshed viewer (``human``); None without
        a render mode.  Call after :meth:`reset`."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode (rgb_array or human)")
            return None
        sim = self._sim
        if sim is None:
            raise RuntimeError("call reset() before render()")
        if self.render_mode == "human":
            self._show(sim)
            return None
        from paddysim.physics.render import TrialRenderer

        if self._renderer is None or self._renderer.model is not sim.model:
            if self._renderer is not None:
                self._renderer.close()
            self._renderer = TrialRenderer(sim.model, width=self.width, height=self.height)
        return self._renderer.frame(sim.data)

    def close(self) -> None:
        """Release the simulator, the renderer and the viewer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        self._sim = None
        self._features = None

    # -- internals -------------------------------------------------------------------

    def _simulator(self, height: float, run_up: float) -> Simulator:
        """The simulator for this height and run-up (m): the previous one when its scene is
        unchanged (its reset restores every state it changed), else a freshly built one."""
        ridge = replace(
            self.scene_params.ridge,
            height=height,
            orientation=self.params.orientation,
            run_up=run_up,
        )
        scene = replace(self.scene_params, ridge=ridge)
        if self._sim is None or self._sim.params != scene:
            self._sim = Simulator(
                scene,
                imu=self.imu_params,
                randomization=self.randomization,
                wheel_sensors=self.wheel_sensor_params,
            )
        return self._sim

    def _risk_profile(self) -> Any:
        """The detector profile of the risk row, loaded once (None without a risk model)."""
        if not hasattr(self, "_profile"):
            from detector.profiles import load_profile

            profile = load_profile(RISK_PROFILE)
            has_model = profile.risk_model(has_wheels=self.params.proprioception) is not None
            self._profile = profile if has_model else None
        return self._profile

    def _show(self, sim: Simulator) -> None:
        """Open (or refresh) the MuJoCo viewer window for ``render_mode="human"``."""
        if self._viewer is not None and self._viewer_model is not sim.model:
            self._viewer.close()
            self._viewer = None
        if self._viewer is None:
            import mujoco.viewer

            self._viewer = mujoco.viewer.launch_passive(sim.model, sim.data)
            self._viewer_model = sim.model
        self._viewer.sync()

    def _end_flags(self, state: SimState, u: FloatArray) -> tuple[_Flags, bool]:
        """Terminal events of this step (before truncation) and whether it touches the ridge."""
        p = self.params
        t = self._steps * self.dt
        touching = state.ridge_normal > p.outcome.contact_threshold
        if touching and self._t_contact is None:
            self._t_contact = t
        u_l, u_r = float(u[0]), float(u[1])
        self._u_hist.append((u_l + u_r) / 2.0)  # = np.mean(u), bitwise, without its overhead
        no_progress = self._strand.push(t, float(state.pos[0]), bool(touching))
        commanding = (
            len(self._u_hist) == self._strand_steps
            and float(np.mean(self._u_hist)) >= p.strand_min_command
        )
        stopped = abs(u_l) <= p.stop_command and abs(u_r) <= p.stop_command and not touching
        self._stopped_steps = self._stopped_steps + 1 if stopped else 0
        reached = float(state.pos[0]) - p.outcome.robot_rear_offset > self._goal_x
        stranded = not reached and no_progress and commanding
        aborted = not (reached or stranded) and self._stopped_steps >= self._abort_steps
        half_tank = self.scene_params.tank.width / 2
        left_tank = not (reached or stranded or aborted) and (
            abs(float(state.pos[1])) + _lateral_half_extent(state.quat, p.robot_half_width_m)
            > half_tank - WALL_CONTACT_MARGIN_M
        )
        flags = _Flags(
            reached_goal=reached, stranded=stranded, aborted=aborted, left_tank=left_tank
        )
        return flags, bool(touching)

    def _episode_height(self, options: dict[str, Any] | None) -> float:
        """This episode's ridge height, m: options > fixed argument > draw from the range."""
        p = self.params
        if options and "ridge_height_m" in options:
            h = float(options["ridge_height_m"])
            if not (0.0 <= h <= MAX_RIDGE_HEIGHT_M):
                raise ValueError(
                    f"options['ridge_height_m'] must be in 0..{MAX_RIDGE_HEIGHT_M} m, got {h!r}"
                )
            return h
        if p.ridge_height_m is not None:
            return float(p.ridge_height_m)
        lo, hi = p.ridge_height_range_m
        return float(self.np_random.uniform(lo, hi))

    def _episode_run_up(self, options: dict[str, Any] | None) -> float:
        """This episode's run-up, m: options > fixed argument > draw from the range."""
        p = self.params
        if options and "run_up_m" in options:
            r = float(options["run_up_m"])
            if not (math.isfinite(r) and r >= 0.0):
                raise ValueError(f"options['run_up_m'] must be a finite number >= 0 m, got {r!r}")
            return r
        if p.run_up_m is not None:
            return float(p.run_up_m)
        lo, hi = p.run_up_range_m
        return float(self.np_random.uniform(lo, hi))

    def _push_sample(self, sample: ImuSample, u: FloatArray) -> None:
        """Feed one sample to the detector features and append its vector to the history."""
        feats = self._features
        parts = [sample.accel, sample.gyro, sample.angles[:2], u]
        reading: tuple[FloatArray, FloatArray] | None = None
        wheels: tuple[float, float, float, float] | None = None
        if self._wheels is not None:
            sim = self._sim
            assert sim is not None
            truth = sim.latest_wheel_truth()  # angle, speed, torque; left then right
            reading = self._wheels.push(truth[0:2], truth[4:6])
            effort = reading[1] * self._wheels.torque_constant  # N m, the plug-in convention
            wheels = (
                float(reading[0][0]),
                float(reading[0][1]),
                float(effort[0]),
                float(effort[1]),
            )
        if feats is not None:
            sim = self._sim
            assert sim is not None
            t = (sim.sample_index - 1) * self.dt  # s since the simulator's reset
            if wheels is None:
                feats.push(t, sample.accel, sample.gyro, float(np.mean(u)))
            else:
                feats.push(t, sample.accel, sample.gyro, float(np.mean(u)), wheels)
            parts.append(feats.values)
        if reading is not None:
            w_hi = self._wheel_hi
            parts.append(np.clip(np.concatenate(reading), -w_hi, w_hi))
        self._frames.append(np.concatenate(parts).astype(np.float64))

    def _observation(self) -> FloatArray:
        """The last ``history`` sample vectors, oldest first (the settle's first repeated
        when the history is longer than the settle)."""
        frames = list(self._frames)
        pad = [frames[0]] * (self.params.history - len(frames))
        return np.concatenate(pad + frames)

    def _info(
        self, state: SimState, flags: _Flags, terms: dict[str, float] | None
    ) -> dict[str, Any]:
        """Ground truth and episode bookkeeping (never part of the observation)."""
        info: dict[str, Any] = {
            "t": self._steps * self.dt,  # s of control in this episode
            "x_position": float(state.pos[0]),  # m, base link, world X
            "y_position": float(state.pos[1]),  # m, world Y
            "x_velocity": float(state.linvel[0]),  # m/s, world X
            "position": state.pos.copy(),  # m, world
            "quaternion": state.quat.copy(),  # (w, x, y, z), world <- base
            "wheel_speed": state.wheel_speed.copy(),  # rad/s, left and right
            "ridge_normal_force": float(state.ridge_normal),  # N
            "ridge_height": self._height,  # m
            "run_up": self._run_up,  # m, robot front to the ridge's near face at reset
            "goal_x": self._goal_x,  # m, world X the robot's rear must pass
            "t_contact": self._t_contact,  # s of control at first ridge contact, or None
            "sim_seed": self._sim_seed,
            "reached_goal": flags.reached_goal,
            "stranded": flags.stranded,
            "aborted": flags.aborted,
            "left_tank": flags.left_tank,
            "timed_out": flags.timed_out,
            "diverged": flags.diverged,
            "end_reason": flags.end_reason,
        }
        feats = self._features
        if feats is not None:
            info["collision_detected"] = feats.t_detection is not None
            info["t_detection"] = feats.t_detection  # s of control, decision time, or None
            info["t_collision_estimate"] = feats.t_collision_estimate  # s of control, or None
            risk = feats.risk
            info["p_stranded"] = risk.p_stranded if risk is not None else None  # newest, or None
            info["t_risk"] = risk.t_risk if risk is not None else None  # s of control, or None
        if terms is not None:
            info.update(terms)
        return self._select(info)

    def _select(self, info: dict[str, Any]) -> dict[str, Any]:
        """``info`` restricted to ``info_keys`` (all of it when None)."""
        keys = self.info_keys
        if keys is None:
            return info
        return {k: info[k] for k in keys if k in info}

    def _diverged(
        self, u: FloatArray, error: str
    ) -> tuple[FloatArray, float, bool, bool, dict[str, Any]]:
        """A failed simulation ends the episode: last observation, control cost only."""
        sim = self._sim
        assert sim is not None
        self._steps += 1
        terms = {
            "reward_progress": 0.0,
            "reward_goal": 0.0,
            "reward_ctrl": -self.control_cost(u),
            "reward_strand": 0.0,
            "reward_abort": 0.0,
        }
        info = self._info(sim.state(), _Flags(diverged=True), terms)
        if self.info_keys is None or INFO_KEY_ERROR in self.info_keys:
            info[INFO_KEY_ERROR] = error
        self._sim = None  # the physics state is unusable: reset() is required
        return self._last_obs.copy(), float(sum(terms.values())), True, False, info


#: Why a RidgeCrossingEnv refuses to be copied or pickled.
_NOT_COPYABLE = (
    "a RidgeCrossingEnv cannot be copied or pickled: the copy's MuJoCo physics would "
    "differ from the original's from its second step; make a new env with the same "
    "arguments and reset(seed=...) it (vector envs take env factories)"
)


def _indent(text: str, prefix: str) -> str:
    return "\n".join(prefix + line if line else line for line in text.splitlines())


RidgeCrossingEnv.__doc__ = (RidgeCrossingEnv.__doc__ or "").replace(
    "    ARGUMENTS_TABLE", _indent(arguments_table(), "    ")
)


def _lateral_half_extent(quat: np.ndarray, half_width: float) -> float:
    """Half of the robot's footprint across the tank (m) at its heading (nearly level body)."""
    yaw = 2.0 * np.arctan2(quat[3], quat[0])
    return float(abs(np.cos(yaw)) * half_width + abs(np.sin(yaw)) * ROBOT_FRONT_OFFSET)
