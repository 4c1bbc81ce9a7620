"""The task of ``paddysim/RidgeCrossing-v0``: episode draws, rewards and episode ends.

:class:`RidgeTask` draws each episode's ridge height, simulator seed and run-up (the
run-up through :func:`paddysim.physics.runup.uniform_run_up`) and applies the episode-end
rules (the stranding rule is :mod:`paddysim.trial.outcome`'s); :class:`RewardTerms` (a
mixin of the env) holds the reward terms.
:data:`TASK_DESCRIPTION` is the "Description" section of the env's docstring,
:data:`TASK_DOC` its "Rewards", "Starting State" and "Episode End" sections.  Frame: world
W (REP-103: X along the tank, Y left, Z up).  Units SI (m, s; commands as a fraction of
the motors' no-load speed).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from paddysim.envs.params import MAX_RIDGE_HEIGHT_M, RidgeCrossingParams
from paddysim.physics.params import SceneParams
from paddysim.physics.runup import drive_extension_s, uniform_run_up
from paddysim.physics.scene import ROBOT_FRONT_OFFSET
from paddysim.physics.simulator import SimState
from paddysim.trial.outcome import StrandingWindow

FloatArray = NDArray[np.float64]

#: The keys of ``reset(options=...)``: this episode's ridge height and run-up, m.
RESET_OPTIONS = ("ridge_height_m", "run_up_m")
#: Steps (0.05 s) after which Gymnasium's ``TimeLimit`` truncates an episode of the
#: registered id: 50 s, twice the longest mission of the default ranges (20 s plus the
#: 0.80 m run-up's 5.6 s), so the task's own time limit ends every default episode first.
MAX_EPISODE_STEPS = 1000
#: m, distance to the side wall at which the robot counts as touching it (its float
#: corners reach the wall first when it is yawed).
WALL_CONTACT_MARGIN_M = 0.005

#: The "Description" section of ``RidgeCrossingEnv.__doc__``.
TASK_DESCRIPTION = """\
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
:class:`paddysim.physics.simulator.Simulator`; one step is one IMU period, ``dt = 0.05 s``."""

#: The "Rewards", "Starting State" and "Episode End" sections of ``RidgeCrossingEnv.__doc__``.
TASK_DOC = """\
## Rewards

``reward = progress_reward + goal_reward - ctrl_cost - strand_cost - abort_cost``,
each term a method and each in ``info`` under ``reward_<term>`` (costs as negative
numbers, so the ``reward_*`` values sum to the reward):

- *progress_reward*: ``progress_reward_weight * dx``, dx the base link's world-X
  travel over the step, m (negative when backing off).
- *ctrl_cost*: ``ctrl_cost_weight * (u_left^2 + u_right^2)`` of the applied commands.
- *goal_reward*: ``goal_reward`` once, on reaching the goal line.
- *strand_cost*: ``strand_penalty`` once, on stranding, including a robot the time
  limit finds still touching the ridge.
- *abort_cost*: ``abort_penalty`` once, on a safe stop, on leaving the tank's side,
  or when the time limit finds the robot clear of the ridge short of the goal.

Every cost is charged on a terminal step only (never on a truncation).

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

6. *time limit*: after ``time_limit_s`` of control (400 steps by default at the paper's
   0.30 m run-up; with ``stretch_time_limit`` each episode's limit moves by its run-up's
   extra drive time, ``(run_up - 0.30 m) / 0.09 m/s``, as a trial's motor-on time does)
   the mission is over and judged: still touching the ridge, the robot is stranded
   (``info["stranded"]``, the strand cost: a robot left on the ridge); clear of it short
   of the goal, it timed out (``info["timed_out"]``, the abort cost).  The limit is part
   of the task (a trial's motor-on window), so it terminates (Pardo et al., "Time Limits
   in Reinforcement Learning", ICML 2018): charging a cost *and* truncating would tell a
   bootstrapping learner the episode could have gone on; truncating without the cost
   would pay a robot for creeping or dithering until the clock runs out instead of
   stopping.

Truncation: only Gymnasium's ``TimeLimit`` of the registered id
(``spec.max_episode_steps`` = :data:`MAX_EPISODE_STEPS`, 50 s: twice the longest
mission of the default run-up range), which a mission with a longer run-up (``options``)
can reach; no cost is charged then.  ``info["end_reason"]`` names the event in one word."""


@dataclass(frozen=True, kw_only=True)
class EndFlags:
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


@dataclass(frozen=True)
class EpisodeDraw:
    """One episode's draws: ridge height (m), run-up (m, robot front to the ridge's near
    face at reset) and the simulator's seed."""

    ridge_height: float
    run_up: float
    sim_seed: int


def whole_steps(seconds: float, dt: float, name: str, minimum: int) -> int:
    """``seconds`` (s) in steps of ``dt`` (s), rounded; ValueError naming ``name`` when
    fewer than ``minimum``."""
    n = round(seconds / dt)
    if n < minimum:
        raise ValueError(f"{name} = {seconds:g} s is shorter than {minimum} step(s) of {dt:g} s")
    return n


def check_reset_options(options: dict[str, Any] | None) -> None:
    """ValueError naming the unknown keys of ``reset(options=...)``."""
    unknown = sorted(set(options or {}) - set(RESET_OPTIONS))
    if unknown:
        raise ValueError(
            f"unknown reset option(s) {unknown}; the options are {list(RESET_OPTIONS)}"
        )


def lateral_half_extent(quat: FloatArray, half_width: float) -> float:
    """Half of the robot's footprint across the tank (m) at its heading (nearly level
    body; ``quat`` (w, x, y, z), world <- base; ``half_width`` m)."""
    yaw = 2.0 * np.arctan2(quat[3], quat[0])
    return float(abs(np.cos(yaw)) * half_width + abs(np.sin(yaw)) * ROBOT_FRONT_OFFSET)


class RewardTerms:
    """The reward terms, each a method (a mixin of the env: a subclass may override one).

    Needs ``params``, the :class:`~paddysim.envs.params.RidgeCrossingParams` (weights and
    penalties); :meth:`reward_terms` calls the five term methods.
    """

    params: RidgeCrossingParams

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

    def reward_terms(self, dx: float, u: FloatArray, flags: EndFlags) -> dict[str, float]:
        """The ``reward_*`` terms of a step (costs negative; they sum to the reward)."""
        return {
            "reward_progress": self.progress_reward(dx),
            "reward_goal": self.goal_reward(flags.reached_goal),
            "reward_ctrl": -self.control_cost(u),
            "reward_strand": -self.strand_cost(flags.stranded),
            "reward_abort": -self.abort_cost(flags.aborted or flags.left_tank or flags.timed_out),
        }

    def diverged_terms(self, u: FloatArray) -> dict[str, float]:
        """The ``reward_*`` terms of a diverged step: the control cost only."""
        return {
            "reward_progress": 0.0,
            "reward_goal": 0.0,
            "reward_ctrl": -self.control_cost(u),
            "reward_strand": 0.0,
            "reward_abort": 0.0,
        }


class RidgeTask:
    """Episode draws and episode-end rules of one env.

    Args:
        params: the task parameters.
        scene: the physical scene (its ridge height, orientation and run-up are replaced
            per episode).
        dt: one env step, s (the IMU period).
    """

    def __init__(self, params: RidgeCrossingParams, scene: SceneParams, dt: float) -> None:
        self.params = params
        self.scene = scene
        self.dt = dt
        p = params
        whole_steps(p.time_limit_s, dt, "time_limit_s", minimum=1)  # checks the value
        self.settle_steps = whole_steps(p.settle_s, dt, "settle_s", minimum=0)
        self.strand_steps = whole_steps(p.outcome.strand_window, dt, "strand_window", 1)
        self.abort_steps = whole_steps(p.abort_window_s, dt, "abort_window_s", minimum=1)
        self.steps = 0  # steps of control in this episode

    # -- episode draws -----------------------------------------------------------------

    def draw(self, rng: np.random.Generator, options: dict[str, Any] | None) -> EpisodeDraw:
        """This episode's draws from the env's ``rng``, in this order: the ridge height,
        the simulator's seed, the run-up (``options`` as ``reset(options=...)``)."""
        check_reset_options(options)
        height = self.episode_height(rng, options)
        sim_seed = self.simulator_seed(rng)
        run_up = self.episode_run_up(rng, options)
        return EpisodeDraw(ridge_height=height, run_up=run_up, sim_seed=sim_seed)

    def episode_height(self, rng: np.random.Generator, options: dict[str, Any] | None) -> float:
        """This episode's ridge height, m: options > fixed argument > draw from the range
        (one ``rng.uniform``)."""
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
        return float(rng.uniform(lo, hi))

    @staticmethod
    def simulator_seed(rng: np.random.Generator) -> int:
        """This episode's simulator seed (one ``rng.integers``)."""
        return int(rng.integers(0, 2**63 - 1))

    def episode_run_up(self, rng: np.random.Generator, options: dict[str, Any] | None) -> float:
        """This episode's run-up, m: options > fixed argument > draw from the range
        (:func:`paddysim.physics.runup.uniform_run_up`: one ``rng.uniform``, also from a
        degenerate range)."""
        p = self.params
        if options and "run_up_m" in options:
            r = float(options["run_up_m"])
            if not (math.isfinite(r) and r >= 0.0):
                raise ValueError(f"options['run_up_m'] must be a finite number >= 0 m, got {r!r}")
            return r
        if p.run_up_m is not None:
            return float(p.run_up_m)
        return uniform_run_up(p.run_up_range_m, rng)

    def episode_scene(self, height: float, run_up: float) -> SceneParams:
        """The scene of an episode with a ridge ``height`` m high, ``run_up`` m ahead."""
        ridge = replace(
            self.scene.ridge, height=height, orientation=self.params.orientation, run_up=run_up
        )
        return replace(self.scene, ridge=ridge)

    def episode_steps(self, run_up: float) -> int:
        """Steps before truncation of an episode with ``run_up`` m (the time limit moved by
        its extra drive time with ``stretch_time_limit``)."""
        p = self.params
        limit = p.time_limit_s + (drive_extension_s(run_up) if p.stretch_time_limit else 0.0)
        return max(1, round(limit / self.dt))

    # -- episode end -----------------------------------------------------------------

    def begin(self, *, goal_x: float, x0: float, limit_steps: int) -> None:
        """Start the episode's bookkeeping: goal line at world X ``goal_x`` (m), the base
        link at ``x0`` (m), truncation after ``limit_steps`` (:meth:`episode_steps`)."""
        self.goal_x = goal_x
        self.limit_steps = limit_steps
        self.steps = 0
        self.stopped_steps = 0
        self.t_contact: float | None = None  # s of control at the first ridge contact
        self.strand = StrandingWindow(self.dt, self.params.outcome)
        self.strand.clear(0.0, x0)
        self.u_hist: deque[float] = deque(maxlen=self.strand_steps)

    def end_flags(self, state: SimState, u: FloatArray) -> tuple[EndFlags, bool]:
        """Terminal events of this step (before truncation) and whether it touches the
        ridge; call once per step, after counting it in :attr:`steps`."""
        p = self.params
        t = self.steps * self.dt
        touching = state.ridge_normal > p.outcome.contact_threshold
        if touching and self.t_contact is None:
            self.t_contact = t
        u_l, u_r = float(u[0]), float(u[1])
        self.u_hist.append((u_l + u_r) / 2.0)  # = np.mean(u), bitwise, without its overhead
        no_progress = self.strand.push(t, float(state.pos[0]), bool(touching))
        commanding = (
            len(self.u_hist) == self.strand_steps
            and float(np.mean(self.u_hist)) >= p.strand_min_command
        )
        stopped = abs(u_l) <= p.stop_command and abs(u_r) <= p.stop_command and not touching
        self.stopped_steps = self.stopped_steps + 1 if stopped else 0
        reached = float(state.pos[0]) - p.outcome.robot_rear_offset > self.goal_x
        stranded = not reached and no_progress and commanding
        aborted = not (reached or stranded) and self.stopped_steps >= self.abort_steps
        half_tank = self.scene.tank.width / 2
        left_tank = not (reached or stranded or aborted) and (
            abs(float(state.pos[1])) + lateral_half_extent(state.quat, p.robot_half_width_m)
            > half_tank - WALL_CONTACT_MARGIN_M
        )
        flags = EndFlags(
            reached_goal=reached, stranded=stranded, aborted=aborted, left_tank=left_tank
        )
        return flags, bool(touching)

    def episode_end(self, state: SimState, u: FloatArray) -> tuple[EndFlags, bool]:
        """This step's flags and whether they end the episode (``terminated``).

        The mission's time limit (``limit_steps`` steps) is part of the task: reaching it
        short of the goal is judged, and terminal.  Left on the ridge, the robot is
        stranded whatever it commands; clear of the ridge, it timed out (the abort cost).
        Truncation is not the task's: Gymnasium's ``TimeLimit`` (the registered
        ``max_episode_steps``) sets it, beyond every mission of the default ranges."""
        flags, touching = self.end_flags(state, u)
        ended = flags.reached_goal or flags.stranded or flags.aborted or flags.left_tank
        if not ended and self.steps >= self.limit_steps:
            flags = replace(flags, stranded=touching, timed_out=not touching)
            ended = True
        return flags, ended
