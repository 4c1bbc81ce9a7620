"""Gymnasium task: drive the float robot across (or away from) a soft ridge of unknown height.

The physics is :class:`paddysim.simulator.Simulator`; this module holds only the task
(observation, reward, episode start and end).  Frames: world W (REP-103: X along the
tank, Y left, Z up) for the ground truth in ``info``; the IMU's sensor frame X'-Y'-Z' for
the observation.  Units SI (m, s, rad, m/s^2, rad/s, N).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from detector.detect import OnlineDetector, band_powers
from detector.wavelets import get_wavelet
from paddysim.errors import SimulationDiverged
from paddysim.imu import ImuParams, ImuSample
from paddysim.outcome import OutcomeParams
from paddysim.params import Orientation, Randomization, SceneParams
from paddysim.scene import ROBOT_FRONT_OFFSET
from paddysim.simulator import SimState, Simulator

FloatArray = NDArray[np.float64]

#: Highest ridge height the task accepts, m (the trial configuration's limit, params.py).
MAX_RIDGE_HEIGHT_M = 0.10

#: Observation layout (indices into the observation vector).
OBS_ACCEL = slice(0, 3)  # specific force X'Y'Z', m/s^2
OBS_GYRO = slice(3, 6)  # angular rate X'Y'Z', rad/s
OBS_ROLL = 6  # fused roll, rad
OBS_PITCH = 7  # fused pitch, rad (> 0 nose down)
OBS_COMMAND = slice(8, 10)  # last wheel commands (left, right), -
OBS_DETECTOR = slice(10, 15)  # optional detector features (see the class docstring)
N_OBS_IMU = 10
N_OBS_DETECTOR = 5

#: Clipping ranges of the detector features (the observation space's bounds).
BETA_LIMIT = 1.0e3  # 1/s, |beta_hat| beyond this is clipped (EKF values are O(10))
BAND_DB_RANGE = (-60.0, 40.0)  # dB re the series variance; low end also = "not yet available"


#: m, distance to the side wall at which the robot counts as touching it (its float
#: corners reach the wall first when it is yawed).
WALL_CONTACT_MARGIN_M = 0.005


@dataclass(frozen=True, kw_only=True)
class RidgeCrossingParams:
    """Task parameters of :class:`RidgeCrossingEnv` (its constructor keywords).

    Sources: [task] a choice of this environment (reason in docs/env.md); [paper] and
    [design] as in :mod:`paddysim.params`; [outcome] ``paddysim.outcome.OutcomeParams``.
    """

    ridge_height_m: float | None = None  # m, fixed height; None: draw from the range [task]
    # m, uniform draw per reset from the env's np_random: the paper's 0-60 mm plus a
    # margin that strands every seed [paper, task]
    ridge_height_range_m: tuple[float, float] = (0.0, 0.070)
    orientation: Orientation = "across"  # ridge's 350 mm side across or along the path [design]
    time_limit_s: float = 20.0  # s of controlled driving before truncation [task]
    # s of zero commands after the simulator's reset before the first observation: the
    # robot settles in the water and the detector's EKF converges [design: trials settle 2 s]
    settle_s: float = 2.0
    goal_offset_m: float = 0.05  # m, goal line beyond the ridge's far face [task]
    # m, half the robot's 240 mm lateral size (the floats): the episode ends when the
    # robot's side reaches the tank's side wall (it scrapes along it from then on) [paper]
    robot_half_width_m: float = 0.12
    progress_reward_weight: float = 100.0  # 1/m, reward per metre of forward (world X) travel
    ctrl_cost_weight: float = 0.01  # per step per unit command^2 summed over both wheels [task]
    goal_reward: float = 50.0  # once, when the robot's rear passes the goal line [task]
    strand_penalty: float = 100.0  # once, when the robot strands [task]
    abort_penalty: float = 20.0  # once, on a safe stop or at the time limit clear of the ridge
    # -, mean wheel command over the stranding window counted as "commanding forward" [task]
    strand_min_command: float = 0.5
    stop_command: float = 0.05  # -, |u| at or below this on both wheels counts as stopped [task]
    abort_window_s: float = 1.0  # s stopped (clear of the ridge) that ends the episode [task]
    detector_features: bool = False  # append the online detector's features [task]
    detector_wavelet: str = "paul"  # mother wavelet of the online detector [paper]
    # contact threshold, stranding window and progress, rear offset [outcome]
    outcome: OutcomeParams = field(default_factory=OutcomeParams)

    def __post_init__(self) -> None:
        h = self.ridge_height_m
        if h is not None and not (0.0 <= h <= MAX_RIDGE_HEIGHT_M):
            raise ValueError(f"ridge_height_m must be in 0..{MAX_RIDGE_HEIGHT_M} m, got {h!r}")
        rng = tuple(self.ridge_height_range_m)
        if len(rng) != 2 or not (0.0 <= rng[0] <= rng[1] <= MAX_RIDGE_HEIGHT_M):
            raise ValueError(
                "ridge_height_range_m must be (low, high) with "
                f"0 <= low <= high <= {MAX_RIDGE_HEIGHT_M} m, got {self.ridge_height_range_m!r}"
            )
        if self.orientation not in ("across", "along"):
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
        get_wavelet(self.detector_wavelet)  # ValueError naming the choices


_DEFAULTS = RidgeCrossingParams()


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


class RidgeCrossingEnv(gym.Env[FloatArray, FloatArray]):
    r"""Cross a soft underwater ridge, or stay clear of it, with a two-wheeled float robot.

    ## Description

    The paddy-field float robot (paper sec. 2.1: 3.45 kg, two 180 mm star wheels, floats
    at the front and rear) starts 0.3 m before a ridge of loose glass beads (100 x 350 mm
    footprint) under 50 mm of water.  The ridge height is unknown to the robot: it is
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
    :class:`paddysim.simulator.Simulator`; one step is one IMU period, ``dt = 0.05 s``.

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
    ``info``.  ``Box(low, high, (10,), float64)``, or ``(15,)`` with
    ``detector_features=True``.  Accel and gyro bounds are the sensor's full scale (it
    saturates there), so every value lies inside the bounds without clipping; the
    detector features are clipped to the bounds listed.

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
    ridge height (unless fixed) and then the simulator's seed, so one seed gives one
    bit-identical episode.  ``options={"ridge_height_m": h}`` fixes this episode's height.

    ## Episode End

    Termination:

    1. *goal*: the robot's rear (base link x - 0.1825 m) passes the goal line,
       ``goal_offset_m`` beyond the ridge's far face (``info["reached_goal"]``).
    2. *stranded* (the physics-based definition of :mod:`paddysim.outcome`): over the last
       ``strand_window`` (2 s) the robot moved forward less than ``strand_progress``
       (10 mm) while its mean wheel command was at least ``strand_min_command`` and it
       is touching the ridge now (normal force above 0.05 N) (``info["stranded"]``).
    3. *aborted*: both commands within ``stop_command`` of zero for ``abort_window_s`` while
       clear of the ridge (``info["aborted"]``): the safe stop.  Doing nothing aborts.
    4. *left_tank*: the robot's footprint (``robot_half_width_m`` x the half length, turned by
       its heading) comes within
       5 mm of the tank's side wall, y = +-width/2 (``info["left_tank"]``): it is scraping
       along the wall.
    5. *diverged*: the simulation failed (:class:`paddysim.errors.SimulationDiverged`);
       ``info["diverged"]`` and ``info["error"]``; the observation repeats the last one
       and the reward is the control cost only.

    Truncation: after ``time_limit_s`` of control (400 steps by default).  If no
    terminal event happened, the robot gets the strand cost when still touching the
    ridge (``info["stranded"]``, a robot left on the ridge) or else the abort cost
    (``info["timed_out"]``).  ``info["end_reason"]`` names the event in one word.

    ## Arguments

    All keyword-only; each reward weight and threshold is a field of
    :class:`RidgeCrossingParams` (units and sources there):

    | Argument               | Default      | Meaning                                           |
    |------------------------|--------------|---------------------------------------------------|
    | ridge_height_m         | None         | fixed ridge height, m (None: draw from the range) |
    | ridge_height_range_m   | (0.0, 0.070) | uniform height range, m                           |
    | orientation            | "across"     | "across" or "along"                               |
    | time_limit_s           | 20.0         | s of control before truncation                    |
    | settle_s               | 2.0          | s of zero commands before the first observation   |
    | goal_offset_m          | 0.05         | goal line beyond the ridge's far face, m          |
    | robot_half_width_m     | 0.12         | half the robot's width (tank-side check), m       |
    | progress_reward_weight | 100.0        | reward per metre of forward travel                |
    | ctrl_cost_weight       | 0.01         | per step per unit command^2                       |
    | goal_reward            | 50.0         | reward on reaching the goal                       |
    | strand_penalty         | 100.0        | cost of stranding                                 |
    | abort_penalty          | 20.0         | cost of a safe stop / time-out clear of the ridge |
    | strand_min_command     | 0.5          | mean command counted as commanding forward        |
    | stop_command           | 0.05         | command magnitude counted as stopped              |
    | abort_window_s         | 1.0          | s stopped that ends the episode                   |
    | detector_features      | False        | append the online detector's 5 features           |
    | detector_wavelet       | "paul"       | "paul", "morlet" or "mexhat"                      |
    | outcome                | default      | ``OutcomeParams``: contact/stranding thresholds   |
    | scene                  | default      | ``SceneParams`` (its ridge height/orientation are |
    |                        |              | replaced by the task's)                           |
    | imu                    | default      | ``ImuParams``                                     |
    | randomization          | default      | ``Randomization``                                 |
    | render_mode            | None         | only None (no rendering)                          |

    Bad values raise ``ValueError`` naming the argument.

    ## Version History

    - v0: initial version (paddysim 0.1.0).
    """

    metadata = {"render_modes": [], "render_fps": 20}  # noqa: RUF012 (Gymnasium's convention)

    def __init__(
        self,
        *,
        ridge_height_m: float | None = _DEFAULTS.ridge_height_m,
        ridge_height_range_m: tuple[float, float] = _DEFAULTS.ridge_height_range_m,
        orientation: Orientation = _DEFAULTS.orientation,
        time_limit_s: float = _DEFAULTS.time_limit_s,
        settle_s: float = _DEFAULTS.settle_s,
        goal_offset_m: float = _DEFAULTS.goal_offset_m,
        robot_half_width_m: float = _DEFAULTS.robot_half_width_m,
        progress_reward_weight: float = _DEFAULTS.progress_reward_weight,
        ctrl_cost_weight: float = _DEFAULTS.ctrl_cost_weight,
        goal_reward: float = _DEFAULTS.goal_reward,
        strand_penalty: float = _DEFAULTS.strand_penalty,
        abort_penalty: float = _DEFAULTS.abort_penalty,
        strand_min_command: float = _DEFAULTS.strand_min_command,
        stop_command: float = _DEFAULTS.stop_command,
        abort_window_s: float = _DEFAULTS.abort_window_s,
        detector_features: bool = _DEFAULTS.detector_features,
        detector_wavelet: str = _DEFAULTS.detector_wavelet,
        outcome: OutcomeParams | None = None,
        scene: SceneParams | None = None,
        imu: ImuParams | None = None,
        randomization: Randomization | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError(
                f"render_mode must be None (this environment does not render), got {render_mode!r}"
            )
        self.params = RidgeCrossingParams(
            ridge_height_m=ridge_height_m,
            ridge_height_range_m=tuple(ridge_height_range_m),  # type: ignore[arg-type]
            orientation=orientation,
            time_limit_s=time_limit_s,
            settle_s=settle_s,
            goal_offset_m=goal_offset_m,
            robot_half_width_m=robot_half_width_m,
            progress_reward_weight=progress_reward_weight,
            ctrl_cost_weight=ctrl_cost_weight,
            goal_reward=goal_reward,
            strand_penalty=strand_penalty,
            abort_penalty=abort_penalty,
            strand_min_command=strand_min_command,
            stop_command=stop_command,
            abort_window_s=abort_window_s,
            detector_features=detector_features,
            detector_wavelet=detector_wavelet,
            outcome=outcome if outcome is not None else OutcomeParams(),
        )
        self.render_mode = render_mode
        self.scene_params = scene if scene is not None else SceneParams()
        self.imu_params = imu if imu is not None else ImuParams()
        self.randomization = randomization if randomization is not None else Randomization()
        self.dt = 1.0 / self.imu_params.rate_hz  # s, one step = one IMU period
        p = self.params
        self._max_steps = self._whole_steps(p.time_limit_s, "time_limit_s", minimum=1)
        self._settle_steps = self._whole_steps(p.settle_s, "settle_s", minimum=0)
        self._strand_steps = self._whole_steps(p.outcome.strand_window, "strand_window", 1)
        self._abort_steps = self._whole_steps(p.abort_window_s, "abort_window_s", minimum=1)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)
        low, high = self._observation_bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float64)
        self._sim: Simulator | None = None
        self._detector: OnlineDetector | None = None

    # -- spaces --------------------------------------------------------------------

    def _whole_steps(self, seconds: float, name: str, minimum: int) -> int:
        n = round(seconds / self.dt)
        if n < minimum:
            raise ValueError(
                f"{name} = {seconds:g} s is shorter than {minimum} step(s) of {self.dt:g} s"
            )
        return n

    def _observation_bounds(self) -> tuple[FloatArray, FloatArray]:
        """Observation-space bounds (see the class docstring's table)."""
        ip = self.imu_params
        roll = min(math.pi, ip.angle_full_scale)
        pitch = min(math.pi / 2, ip.angle_full_scale)
        high = [ip.accel_full_scale] * 3 + [ip.gyro_full_scale] * 3 + [roll, pitch, 1.0, 1.0]
        low = [-v for v in high]
        lo, hi = np.array(low, dtype=np.float64), np.array(high, dtype=np.float64)
        if self.params.detector_features:
            f_lo, f_hi = self._feature_bounds()
            lo, hi = np.concatenate([lo, f_lo]), np.concatenate([hi, f_hi])
        return lo, hi

    def _feature_bounds(self) -> tuple[FloatArray, FloatArray]:
        """Bounds of the 5 detector features (a_x_hat, beta_hat, 2 band powers, flag)."""
        a = self.imu_params.accel_full_scale
        db_lo, db_hi = BAND_DB_RANGE
        lo = np.array([-a, -BETA_LIMIT, db_lo, db_lo, 0.0])
        hi = np.array([a, BETA_LIMIT, db_hi, db_hi, 1.0])
        return lo, hi

    # -- reward terms ----------------------------------------------------------------

    def progress_reward(self, dx: float) -> float:
        """Reward for ``dx`` m of forward (world X) travel of the base link over one step."""
        return self.params.progress_reward_weight * dx

    def control_cost(self, u: FloatArray) -> float:
        """Cost of the applied wheel commands ``u`` (2,), fraction of the no-load speed."""
        return self.params.ctrl_cost_weight * float(np.sum(np.square(u)))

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
        """Start an episode: draw the ridge height and the simulator's seed, settle.

        ``options``: ``{"ridge_height_m": h}`` (m) fixes this episode's height.
        """
        super().reset(seed=seed)
        p = self.params
        height = self._episode_height(options)
        sim_seed = int(self.np_random.integers(0, 2**63 - 1))
        ridge = replace(self.scene_params.ridge, height=height, orientation=p.orientation)
        self._sim = Simulator(
            replace(self.scene_params, ridge=ridge),
            imu=self.imu_params,
            randomization=self.randomization,
        )
        self._height = height
        self._sim_seed = sim_seed
        layout = self._sim.scene.ridge
        self._goal_x = layout.x_far + p.goal_offset_m  # m, world X of the goal line
        self._detector = (
            OnlineDetector(self.dt, wavelet=p.detector_wavelet) if p.detector_features else None
        )
        self._det_ax: deque[float] = deque()
        self._det_beta: deque[float] = deque()
        if self._detector is not None:
            n_win = max(2, round(self._detector.decision.online_window_s / self.dt))
            self._det_ax = deque(maxlen=n_win)
            self._det_beta = deque(maxlen=n_win)
        self._detected_at: float | None = None  # s, episode time of the first detection
        self._detected_estimate: float | None = None  # s, its estimated collision time
        self._features = self._idle_features()
        zero = np.zeros(2)
        sample = self._sim.reset(sim_seed)
        self._feed_detector(sample, zero)
        for _ in range(self._settle_steps):
            sample = self._sim.step(0.0, 0.0)
            self._feed_detector(sample, zero)
        self._steps = 0
        self._stopped_steps = 0
        self._t_contact: float | None = None
        state = self._sim.state()
        self._x_prev = float(state.pos[0])
        self._x_hist: deque[float] = deque([self._x_prev], maxlen=self._strand_steps + 1)
        self._u_hist: deque[float] = deque(maxlen=self._strand_steps)
        self._last_obs = self._observation(sample, zero)
        return self._last_obs.copy(), self._info(state, _Flags(), None)

    def step(self, action: FloatArray) -> tuple[FloatArray, float, bool, bool, dict[str, Any]]:
        """Apply wheel commands for one IMU period (0.05 s); see the class docstring."""
        if self._sim is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be 2 finite wheel commands, got {action!r}")
        u = np.clip(a, -1.0, 1.0)
        p = self.params
        try:
            sample = self._sim.step(float(u[0]), float(u[1]))
        except SimulationDiverged as exc:
            return self._diverged(u, str(exc))
        self._steps += 1
        self._feed_detector(sample, u)
        state = self._sim.state()
        x = float(state.pos[0])
        dx = x - self._x_prev
        self._x_prev = x
        self._x_hist.append(x)
        self._u_hist.append(float(np.mean(u)))
        touching = state.ridge_normal > p.outcome.contact_threshold
        if touching and self._t_contact is None:
            self._t_contact = self._steps * self.dt
        stopped = bool(np.all(np.abs(u) <= p.stop_command)) and not touching
        self._stopped_steps = self._stopped_steps + 1 if stopped else 0
        reached = x - p.outcome.robot_rear_offset > self._goal_x
        stranded = not reached and self._stranded_now(touching)
        aborted = not (reached or stranded) and self._stopped_steps >= self._abort_steps
        half_tank = self.scene_params.tank.width / 2
        left_tank = not (reached or stranded or aborted) and (
            abs(float(state.pos[1])) + _lateral_half_extent(state.quat, p.robot_half_width_m)
            > half_tank - WALL_CONTACT_MARGIN_M
        )
        terminated = reached or stranded or aborted or left_tank
        truncated = not terminated and self._steps >= self._max_steps
        timed_out = truncated and not touching
        stranded = stranded or (truncated and touching)
        flags = _Flags(
            reached_goal=reached,
            stranded=stranded,
            aborted=aborted,
            left_tank=left_tank,
            timed_out=timed_out,
        )
        terms = {
            "reward_progress": self.progress_reward(dx),
            "reward_goal": self.goal_reward(reached),
            "reward_ctrl": -self.control_cost(u),
            "reward_strand": -self.strand_cost(stranded),
            "reward_abort": -self.abort_cost(aborted or left_tank or timed_out),
        }
        reward = float(sum(terms.values()))
        self._last_obs = self._observation(sample, u)
        info = self._info(state, flags, terms)
        return self._last_obs.copy(), reward, terminated, truncated, info

    def close(self) -> None:
        """Release the simulator."""
        self._sim = None
        self._detector = None

    # -- internals -------------------------------------------------------------------

    def _episode_height(self, options: dict[str, Any] | None) -> float:
        """This episode's ridge height, m: options > fixed argument > draw from the range."""
        p = self.params
        unknown = sorted(set(options or {}) - {"ridge_height_m"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; the only one is 'ridge_height_m'")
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

    def _stranded_now(self, touching: bool) -> bool:
        """Stranded [outcome]: no progress over the window, commanding forward, on the ridge."""
        p = self.params
        if not touching or len(self._u_hist) < self._strand_steps:
            return False
        progress = self._x_hist[-1] - self._x_hist[0]
        commanding = float(np.mean(self._u_hist)) >= p.strand_min_command
        return commanding and progress < p.outcome.strand_progress

    def _idle_features(self) -> FloatArray:
        """Detector features before any estimate: zeros, band powers at the floor, no flag."""
        f = np.zeros(N_OBS_DETECTOR)
        f[2:4] = BAND_DB_RANGE[0]
        return f

    def _feed_detector(self, sample: ImuSample, u: FloatArray) -> None:
        """Push one sample to the online detector and refresh its features."""
        det = self._detector
        if det is None:
            return
        sim = self._sim
        assert sim is not None
        t = (sim.sample_index - 1) * self.dt  # s since the simulator's reset
        found = det.push(t, sample.accel, sample.gyro, float(np.mean(u)))
        if found and self._detected_at is None:
            t0 = self._settle_steps * self.dt
            self._detected_at = t - t0
            self._detected_estimate = found[0].t_collision_s - t0
        x = det.state.x
        self._det_ax.append(float(x[1]))
        self._det_beta.append(float(x[5]))
        f = self._idle_features()
        f[0] = x[1]
        f[1] = x[5]
        try:
            bp = band_powers(
                np.array(self._det_ax),
                np.array(self._det_beta),
                self.dt,
                wavelet=det.wavelet,
                decision=det.decision,
            )
            f[2] = bp.accel_db[-1]
            f[3] = bp.beta_db[-1]
        except ValueError:
            pass  # window still shorter than the 2-8 s band needs: keep the floor
        f[4] = 1.0 if self._detected_at is not None else 0.0
        f = np.nan_to_num(f, nan=0.0)  # a failed EKF must not leave the space
        lo, hi = self._feature_bounds()
        self._features = np.clip(f, lo, hi)

    def _observation(self, sample: ImuSample, u: FloatArray) -> FloatArray:
        """The observation vector (see the class docstring's table)."""
        parts = [sample.accel, sample.gyro, sample.angles[:2], u]
        if self.params.detector_features:
            parts.append(self._features)
        return np.concatenate(parts).astype(np.float64)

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
        if self.params.detector_features:
            info["collision_detected"] = self._detected_at is not None
            info["t_detection"] = self._detected_at  # s of control, decision time, or None
            info["t_collision_estimate"] = self._detected_estimate  # s of control, or None
        if terms is not None:
            info.update(terms)
        return info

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
        info["error"] = error
        self._sim = None  # the physics state is unusable: reset() is required
        return self._last_obs.copy(), float(sum(terms.values())), True, False, info


def _lateral_half_extent(quat: np.ndarray, half_width: float) -> float:
    """Half of the robot's footprint across the tank (m) at its heading (nearly level body)."""
    yaw = 2.0 * np.arctan2(quat[3], quat[0])
    return float(abs(np.cos(yaw)) * half_width + abs(np.sin(yaw)) * ROBOT_FRONT_OFFSET)
