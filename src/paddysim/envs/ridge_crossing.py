"""Gymnasium task: drive the float robot across (or away from) a soft ridge of unknown height.

The shell of the task, the dm_control way: the physics is
:class:`paddysim.physics.simulator.Simulator`; the episode draws, rewards and episode ends
are :class:`paddysim.envs.task.RidgeTask`; the observation (layout, history, detector
features, wheel channels) is :class:`paddysim.envs.observation.Observer`; the ``info``
:mod:`paddysim.envs.info`; the pictures :mod:`paddysim.envs.rendering`.  Its parameters are
:class:`paddysim.envs.params.RidgeCrossingParams`.  Frames: world W (REP-103: X along the
tank, Y left, Z up) for the ground truth in ``info``; the IMU's sensor frame X'-Y'-Z' for
the observation.  Units SI (m, s, rad, m/s^2, rad/s, N).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from paddysim.envs.docstring import class_doc
from paddysim.envs.features import BAND_DB_RANGE
from paddysim.envs.info import (
    INFO_KEY_ERROR,
    INFO_KEYS_BASE,
    INFO_KEYS_FEATURES,
    INFO_KEYS_REWARD,
    available_info_keys,
    check_info_keys,
    episode_info,
    select,
)
from paddysim.envs.observation import (
    N_OBS_DETECTOR,
    N_OBS_IMU,
    N_OBS_WHEELS,
    OBS_ACCEL,
    OBS_COMMAND,
    OBS_DETECTOR,
    OBS_GYRO,
    OBS_PITCH,
    OBS_ROLL,
    WHEEL_CURRENT_BOUND,
    WHEEL_SPEED_BOUND,
    Observer,
    observation_slices,
    observation_structure,
    sample_layout,
)
from paddysim.envs.params import MAX_RIDGE_HEIGHT_M, RidgeCrossingParams
from paddysim.envs.rendering import EnvView, check_render_arguments, render_modes
from paddysim.envs.task import (
    RESET_OPTIONS,
    WALL_CONTACT_MARGIN_M,
    EndFlags,
    EpisodeDraw,
    RewardTerms,
    RidgeTask,
)
from paddysim.errors import SimulationDiverged
from paddysim.physics.imu import ImuParams
from paddysim.physics.params import Randomization, SceneParams
from paddysim.physics.render import DEFAULT_HEIGHT, DEFAULT_WIDTH, CameraParams
from paddysim.physics.simulator import SimState, Simulator
from paddysim.physics.wheel_sensors import WheelSensorParams

FloatArray = NDArray[np.float64]

__all__ = [
    "BAND_DB_RANGE",
    "INFO_KEYS_BASE",
    "INFO_KEYS_FEATURES",
    "INFO_KEYS_REWARD",
    "INFO_KEY_ERROR",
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
    "RESET_OPTIONS",
    "WALL_CONTACT_MARGIN_M",
    "WHEEL_CURRENT_BOUND",
    "WHEEL_SPEED_BOUND",
    "RidgeCrossingEnv",
    "RidgeCrossingParams",
    "sample_layout",
]


class RidgeCrossingEnv(RewardTerms, gym.Env[FloatArray, FloatArray]):
    r"""Cross a soft underwater ridge, or stay clear of it, with a two-wheeled float robot.

    TASK_DESCRIPTION

    ## Action Space

    ``Box(-1, 1, (2,), float64)``: wheel commands as a fraction of the motors' no-load speed
    (1.35 rad/s); the velocity servos stall at their torque limit.  Values outside
    [-1, 1] are clipped.

    | Num | Action                      | Min | Max | Unit                 |
    |-----|-----------------------------|-----|-----|----------------------|
    | 0   | left wheel speed command    | -1  | 1   | fraction of no-load  |
    | 1   | right wheel speed command   | -1  | 1   | fraction of no-load  |

    OBSERVATION_DOC

    TASK_DOC

    ARGUMENTS_DOC

    RENDERING_DOC

    ## Version History

    - v0: initial version (paddysim 0.1.0); rendering, ``history`` and the outcome's
      stranding rule (window-end means, contact at any time) added in 0.1.0;
      ``proprioception`` (wheel encoders and motor current, off by default: observations
      unchanged) in 0.1.0.
    """

    #: "human" only where a display exists (MuJoCo's viewer exits the process without one)
    metadata = {"render_modes": render_modes(), "render_fps": 20}  # noqa: RUF012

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
        camera: str | CameraParams = "side",
        info_keys: tuple[str, ...] | list[str] | None = None,
        **task: Any,
    ) -> None:
        check_render_arguments(render_mode, self.metadata["render_modes"], width, height)
        self.params = RidgeCrossingParams.from_keywords(task)
        self.info_keys = check_info_keys(info_keys, self.available_info_keys())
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
        #: Episode draws, reward terms, episode ends.
        self.task = RidgeTask(self.params, self.scene_params, self.dt)
        #: Observation layout, history, detector features, wheel channels.
        self.observer = Observer(
            self.params,
            self.dt,
            self.imu_params,
            self.scene_params.robot.motor,
            self.wheel_sensor_params,
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)
        self.observation_space = self.observer.space
        self._sim: Simulator | None = None
        self._view = EnvView(width, height, camera)
        #: Sizes of the fields of one per-sample vector, in order (Gymnasium MuJoCo v5's
        #: convention); the observation is ``params.history`` such samples, oldest first
        #: (:meth:`observation_slices`).
        self.observation_structure = observation_structure(
            detector_features=self.params.detector_features,
            proprioception=self.params.proprioception,
        )

    def observation_slices(self, sample: int = -1) -> dict[str, slice]:
        """Where each field of :attr:`observation_structure` sits in the flat observation,
        for sample ``sample`` of the history (0 the oldest, -1 the newest)."""
        return observation_slices(self.observation_structure, self.params.history, sample)

    def available_info_keys(self) -> tuple[str, ...]:
        """Every key ``info`` can hold with these parameters (``info_keys`` chooses among
        them): the state and episode keys, the detector's (``detector_features=True``),
        the reward terms (steps only) and ``error`` (a diverged step only)."""
        return available_info_keys(detector_features=self.params.detector_features)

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
        task = self.task
        self._episode = episode = task.draw(self.np_random, options)
        sim = self._simulator(episode)
        goal_x = sim.scene.ridge.x_far + self.params.goal_offset_m  # m, world X of the goal
        t0 = task.settle_steps * self.dt  # s since the simulator's reset: episode t = 0
        self.observer.start(t0, episode.sim_seed)
        zero = np.zeros(2)
        self.observer.push(sim, sim.reset(episode.sim_seed), zero)
        for _ in range(task.settle_steps):
            self.observer.push(sim, sim.step(0.0, 0.0), zero)
        self._ended = False
        state = sim.state()
        self._x_prev = float(state.pos[0])
        task.begin(goal_x=goal_x, x0=self._x_prev, limit_steps=task.episode_steps(episode.run_up))
        self._last_obs = self.observer.observation()
        return self._last_obs.copy(), self._info(state, EndFlags(), None)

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
        self.task.steps += 1
        self.observer.push(self._sim, sample, u)
        state = self._sim.state()
        x = float(state.pos[0])
        dx = x - self._x_prev
        self._x_prev = x
        flags, terminated = self.task.episode_end(state, u)
        truncated = False  # the task's time limit is judged and terminal; TimeLimit truncates
        terms = self.reward_terms(dx, u, flags)
        reward = float(sum(terms.values()))
        self._ended = terminated or truncated
        self._last_obs = self.observer.observation()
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

    def render(self) -> NDArray[np.uint8] | NDArray[np.float32] | None:
        """The current frame (``rgb_array``), its depth (``depth_array``) or a refreshed
        viewer (``human``); None without a render mode.  Call after :meth:`reset`."""
        if self.render_mode is None:
            gym.logger.warn(
                "render() called without a render_mode (rgb_array, depth_array or human)"
            )
            return None
        sim = self._sim
        if sim is None:
            raise RuntimeError("call reset() before render()")
        if self.render_mode == "human":
            self._view.show(sim)
            return None
        if self.render_mode == "depth_array":
            return self._view.depth(sim)
        return self._view.frame(sim)

    def close(self) -> None:
        """Release the simulator, the renderer and the viewer."""
        self._view.close()
        self._sim = None
        self.observer.features = None

    # -- internals -------------------------------------------------------------------

    def _simulator(self, episode: EpisodeDraw) -> Simulator:
        """The simulator of this episode's ridge height and run-up: the previous one when
        its scene is unchanged (its reset restores every state it changed), else a freshly
        built one."""
        scene = self.task.episode_scene(episode.ridge_height, episode.run_up)
        if self._sim is None or self._sim.params != scene:
            self._sim = Simulator(
                scene,
                imu=self.imu_params,
                randomization=self.randomization,
                wheel_sensors=self.wheel_sensor_params,
            )
        return self._sim

    def _info(
        self, state: SimState, flags: EndFlags, terms: dict[str, float] | None
    ) -> dict[str, Any]:
        """Ground truth and episode bookkeeping (never part of the observation), restricted
        to ``info_keys``."""
        info = episode_info(self.task, state, flags, self._episode, self.observer.features, terms)
        return select(info, self.info_keys)

    def _diverged(
        self, u: FloatArray, error: str
    ) -> tuple[FloatArray, float, bool, bool, dict[str, Any]]:
        """A failed simulation ends the episode: last observation, control cost only."""
        sim = self._sim
        assert sim is not None
        self.task.steps += 1
        terms = self.diverged_terms(u)
        info = self._info(sim.state(), EndFlags(diverged=True), terms)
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


RidgeCrossingEnv.__doc__ = class_doc(RidgeCrossingEnv.__doc__ or "")
