"""The steppable simulator: reset with a scene and a seed, step with wheel commands at 20 Hz.

One :meth:`Simulator.step` advances one IMU period (``1 / imu.rate_hz`` s).  Inside it,
every ``substeps`` physics steps (a *block*, 16.7 ms by default) the hydrodynamic forces are
recomputed and applied, the ridge's hardening is updated, and the noiseless IMU inputs and
the ground truth are read from MuJoCo's sensors in bulk (contact sums are done by MuJoCo's
``contact`` sensors, not by a Python loop; MuJoCo computes the sensors only in the block's
last physics step, ``mjDSBL_SENSOR`` being set for the others).  The accelerometer input
of a block is the block-mean specific force (the velocity change of the sensor site over
the block, a boxcar anti-alias filter before the IMU model's own band-limit); the gyro
input is the instantaneous rate.  The wheels' true angle, speed and motor torque are read in
the same bulk read (MuJoCo ``jointpos``/``jointvel``/``actuatorfrc`` sensors) and kept at
every IMU sample; :mod:`paddysim.physics.wheel_sensors` turns them into the encoder and current
readings (``ImuTrace.wheels``).

The trial runner (:mod:`paddysim.trial.run`), the Gymnasium environment and an online
detector all drive this object.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from detector.trace import ImuTrace
from detector.wheels import WheelChannels
from paddysim.errors import SimulationDiverged
from paddysim.physics import kernels
from paddysim.physics.ground_truth import GroundTruthSeries
from paddysim.physics.hydrodynamics import Hydrodynamics
from paddysim.physics.imu import ImuModel, ImuParams, ImuSample
from paddysim.physics.params import Randomization, SceneParams
from paddysim.physics.ridge import RidgeState
from paddysim.physics.scene import Scene, build_scene
from paddysim.physics.wheel_sensors import WheelSensorParams, measure_wheels, noise_rng

FloatArray = NDArray[np.float64]

#: Ground-truth MuJoCo sensors recorded every block (name, width), in order.
_GT_SENSORS = (
    ("base_pos", 3),
    ("base_quat", 4),
    ("base_linvel", 3),
    ("base_angvel", 3),
    ("ridge_net", 7),  # contact sensor, data="found force torque": found, force (3), torque (3)
    ("wheel_left_load", 4),  # data="found force": found, force (3)
    ("wheel_right_load", 4),
    ("bed_net", 4),
)
#: Columns of a ground-truth row after the sensors (name, width): our own per-block values.
_GT_EXTRA = (
    ("ridge_normal", 1),  # N, sum of the ridge contact normal forces (ridge_slots)
    ("buoyancy", 3),  # N, world
    ("drag", 3),  # N, world
    ("ctrl", 2),  # u_m of the left and right wheel
    ("time", 1),  # s, mjData.time at the end of the block
)
#: Columns of the one bulk sensor read per block (name, width); ``gt`` = ``_GT_SENSORS``.
_IMU_INPUTS = (("imu_linvel", 3), ("imu_gyro", 3), ("imu_quat", 4))
#: The wheels' true state, read with them: angle (rad), speed (rad/s), motor torque (N m),
#: left then right (the inputs of :mod:`paddysim.physics.wheel_sensors`).
_WHEEL_INPUTS = (
    ("wheel_left_angle", 1),
    ("wheel_right_angle", 1),
    ("wheel_left_speed", 1),
    ("wheel_right_speed", 1),
    ("wheel_left_torque", 1),
    ("wheel_right_torque", 1),
)
_RIDGE_SLOTS = "ridge_slots"
#: Within a contact sensor's data ("found force ..."): the force, and its normal component.
_CONTACT_FORCE = slice(1, 4)
_CONTACT_NORMAL = 3


def _all_finite(x: FloatArray) -> bool:
    """True when every element of ``x`` is finite (the divergence check, per sample)."""
    if kernels.AVAILABLE:
        return kernels.all_finite(x)
    return bool(np.all(np.isfinite(x)))


def _hardening_update(ridge: RidgeState) -> Callable[[mujoco.MjModel, mujoco.MjData, float], None]:
    """``ridge.update_hardening``, or the same arithmetic compiled when numba is there.

    Kept here rather than in :mod:`paddysim.physics.ridge`, whose source is part of the detector
    profile's physics fingerprint (a change there asks for a re-fingerprint).
    """
    if not (kernels.AVAILABLE and ridge.deformable):
        return ridge.update_hardening
    args = (ridge._plastic_adr, ridge._qpos_spring, ridge._yield0)
    rate, joints = ridge._hardening_rate, ridge._joints

    def update(model: mujoco.MjModel, data: mujoco.MjData, scale: float) -> None:
        kernels.ridge_yield(data.plastic, *args, scale, rate, joints, model.jnt_springyield)

    return update


def _columns(layout: tuple[tuple[str, int], ...]) -> dict[str, slice]:
    """Named column slices of a row packing ``layout`` (name, width) in order."""
    out, start = {}, 0
    for name, width in layout:
        out[name] = slice(start, start + width)
        start += width
    return out


@dataclass(frozen=True, kw_only=True)
class SimState:
    """A light snapshot for controllers and environments (world frame, SI)."""

    t: float  # s
    pos: FloatArray  # base_link position, m
    quat: FloatArray  # base_link orientation (w, x, y, z)
    linvel: FloatArray  # m/s, world
    ridge_normal: float  # N, robot-ridge normal force (sum over contacts)
    wheel_speed: FloatArray  # rad/s, left and right


@dataclass(frozen=True, kw_only=True)
class SceneDraws:
    """One seed's scene randomisation (:class:`paddysim.physics.params.Randomization`)."""

    ridge_scale: float  # factor on the ridge cells' yield forces
    damping_scale: float  # factor on the ridge cells' damping
    lateral_offset: float  # m, initial world Y of the base link
    heading: float  # rad, initial yaw
    wheel_phase: float  # rad, common initial wheel angle
    wheel_phase_offset: float  # rad, left minus right initial wheel angle

    @property
    def wheel_phases(self) -> FloatArray:
        """Initial angle of the left and right wheel, rad."""
        half = self.wheel_phase_offset / 2
        return np.array([self.wheel_phase + half, self.wheel_phase - half])


def seed_streams(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """The independent (scene, IMU) generators of a trial seed (``SeedSequence.spawn``)."""
    scene, imu = np.random.SeedSequence(seed).spawn(2)
    return np.random.default_rng(scene), np.random.default_rng(imu)


def draw_scene(r: Randomization, rng: np.random.Generator) -> SceneDraws:
    """The per-seed scene draws, in the order :meth:`Simulator.reset` has always made them
    (the scene stream of :func:`seed_streams`); the nominal scene when ``r`` is disabled."""
    if not r.enabled:
        return SceneDraws(
            ridge_scale=1.0,
            damping_scale=1.0,
            lateral_offset=0.0,
            heading=0.0,
            wheel_phase=0.0,
            wheel_phase_offset=0.0,
        )
    ridge_scale = 1.0 + rng.uniform(-r.ridge_strength, r.ridge_strength)
    damping_scale = 1.0 + rng.uniform(-r.ridge_strength, r.ridge_strength)
    y0 = rng.normal(0.0, r.lateral_offset)
    yaw = rng.normal(0.0, r.heading)
    common = rng.uniform(0.0, 2 * np.pi / 8) if r.wheel_phase else 0.0
    offset = rng.normal(0.0, r.wheel_phase_offset) if r.wheel_phase else 0.0
    return SceneDraws(
        ridge_scale=float(ridge_scale),
        damping_scale=float(damping_scale),
        lateral_offset=float(y0),
        heading=float(yaw),
        wheel_phase=float(common),
        wheel_phase_offset=float(offset),
    )


class Simulator:
    """MuJoCo simulation of the float robot in the tank, with buoyancy, drag, ridge and IMU.

    Args:
        scene: scene parameters (robot, water, bed, ridge, tank, numerics).
        imu: IMU model parameters.
        randomization: what each seed randomises.
        wheel_sensors: the wheel encoders and current sensors.
    """

    def __init__(
        self,
        scene: SceneParams,
        *,
        imu: ImuParams | None = None,
        randomization: Randomization | None = None,
        wheel_sensors: WheelSensorParams | None = None,
    ) -> None:
        self.params = scene
        self.imu_params = imu if imu is not None else ImuParams()
        self.wheel_sensor_params = (
            wheel_sensors if wheel_sensors is not None else WheelSensorParams()
        )
        self.randomization = randomization if randomization is not None else Randomization()
        self.scene: Scene = build_scene(scene)
        m = self.scene.model
        self.model = m
        self.data = mujoco.MjData(m)
        self.hydro = Hydrodynamics(
            m,
            self.scene.displacing_geoms,
            self.scene.displacing_half_size,
            scene.water,
            gravity=float(-m.opt.gravity[2]),
        )
        self.ridge = RidgeState(m, scene.ridge)
        self.update_hardening = _hardening_update(self.ridge)
        self._nominal_damping = m.dof_damping.copy()
        period = 1.0 / self.imu_params.rate_hz
        block = scene.sim.timestep * scene.sim.substeps
        self.blocks_per_sample = round(period / block)
        if abs(self.blocks_per_sample * block - period) > 1e-9 or self.blocks_per_sample < 1:
            raise ValueError(
                f"IMU period {period} s is not a whole number of {block} s blocks "
                "(timestep x substeps)"
            )
        if self.imu_params.oversample != self.blocks_per_sample:
            raise ValueError(
                f"ImuParams.oversample ({self.imu_params.oversample}) must equal the blocks "
                f"per IMU sample ({self.blocks_per_sample})"
            )
        self._sensor_index(m)
        self._gravity = m.opt.gravity.copy()
        self._reset_done = False

    # -- set-up --------------------------------------------------------------------

    def _sensor_index(self, m: mujoco.MjModel) -> None:
        def span(name: str) -> NDArray[np.int_]:
            s = m.sensor(name)
            return np.arange(s.adr[0], s.adr[0] + s.dim[0])

        self._gt_idx = np.concatenate([span(n) for n, _ in _GT_SENSORS])
        self._gt_cols = _columns(_GT_SENSORS + _GT_EXTRA)
        self.gt_width = self._gt_cols["time"].stop  # columns of a ground-truth row
        slots = span(_RIDGE_SLOTS).reshape(-1, 4)  # found, fx (normal), fy, fz
        self._slot_normal_idx = slots[:, 1]
        self._imu_idx = np.concatenate([span(n) for n, _ in _IMU_INPUTS])
        self._wheel_idx = np.concatenate([span(n) for n, _ in _WHEEL_INPUTS])
        self._imu_site = m.site("imu_site").id
        self._start_key = m.key("start").id
        # One bulk read per block: IMU inputs, ground-truth sensors, ridge contact normals.
        self._raw_cols = _columns(
            (
                *_IMU_INPUTS,
                ("gt", self._gt_idx.size),
                ("slots", self._slot_normal_idx.size),
                ("wheels", self._wheel_idx.size),
            )
        )
        self._raw_idx = np.concatenate(
            [self._imu_idx, self._gt_idx, self._slot_normal_idx, self._wheel_idx]
        )

    # -- public API ----------------------------------------------------------------

    def reset(self, seed: int) -> ImuSample:
        """Reset to the start pose with this seed's randomisation; return the first sample.

        Every random draw of the trial comes from ``numpy.random.default_rng`` streams
        spawned from ``seed`` (scene randomisation and IMU noise are independent streams).
        """
        m, d = self.model, self.data
        rng_scene, rng_imu = seed_streams(seed)
        mujoco.mj_resetDataKeyframe(m, d, self._start_key)  # models/robot.xml: key "start"
        draws = draw_scene(self.randomization, rng_scene)
        self.ridge_scale = draws.ridge_scale
        m.dof_damping[:] = self._nominal_damping
        ridge_dofs = self._ridge_dofs()
        m.dof_damping[ridge_dofs] = self._nominal_damping[ridge_dofs] * draws.damping_scale
        self.ridge.update_hardening(m, d, self.ridge_scale)
        d.qpos[1] = draws.lateral_offset
        yaw = draws.heading
        d.qpos[3:7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
        for k, j in enumerate(self.scene.wheel_joints):
            d.qpos[m.jnt_qposadr[j]] = draws.wheel_phases[k]
        mujoco.mj_forward(m, d)
        self.imu = ImuModel(self.imu_params, rng_imu)
        self._wheel_truth: list[FloatArray] = []
        self._imu_rows: list[tuple[FloatArray, FloatArray, FloatArray]] = []
        self._motor_rows: list[float] = []
        # Per sample, what the ground truth is built from (lazily, in ground_truth()):
        # the bulk sensor rows, the net hydro forces, the block end times, the commands.
        self._gt_raw: list[FloatArray] = []
        self._gt_hydro: list[FloatArray] = []
        self._gt_times: list[FloatArray] = []
        self._gt_ctrl: list[FloatArray] = []
        self._gt_rows: list[int] = []
        self._prev_site_vel = d.sensordata[self._imu_idx[:3]].copy()
        self._prev_vel_buf = np.empty((self.blocks_per_sample, 3))
        self._imu_in = np.empty((self.blocks_per_sample, 6))  # [accel, gyro] per block
        self._warnings = d.warning.number  # a live view of MuJoCo's warning counters
        self._warn0 = self._warning_count()
        self._reset_done = True
        self.seed = seed
        self.sample_index = 0
        return self._advance(np.zeros(2))

    def step(self, u_left: float, u_right: float) -> ImuSample:
        """Advance one IMU period with wheel commands u in [-1, 1] (fraction of no-load speed).

        Raises:
            SimulationDiverged: the state became non-finite or MuJoCo flagged bad accelerations.
        """
        if not self._reset_done:
            raise RuntimeError("call reset(seed) before step()")
        u_l, u_r = float(u_left), float(u_right)
        if math.isnan(u_l) or math.isnan(u_r):  # +-inf clip to +-1, as np.clip does
            raise ValueError(f"wheel commands must be finite, got {u_left}, {u_right}")
        return self._advance(np.array([min(max(u_l, -1.0), 1.0), min(max(u_r, -1.0), 1.0)]))

    def state(self) -> SimState:
        """A snapshot of the robot's state and the current ridge contact force."""
        d = self.data
        sd = d.sensordata
        m = self.model
        return SimState(
            t=float(d.time),
            pos=sd[self._gt_idx[self._gt_cols["base_pos"]]],
            quat=sd[self._gt_idx[self._gt_cols["base_quat"]]],
            linvel=sd[self._gt_idx[self._gt_cols["base_linvel"]]],
            ridge_normal=float(np.abs(sd[self._slot_normal_idx]).sum()),
            wheel_speed=d.qvel[m.jnt_dofadr[self.scene.wheel_joints]].copy(),
        )

    def imu_trace(self) -> ImuTrace:
        """All IMU samples so far as an :class:`ImuTrace` (t[0] = 0 at the reset sample)."""
        n = len(self._imu_rows)
        dt = 1.0 / self.imu_params.rate_hz
        acc = np.array([r[0] for r in self._imu_rows]).reshape(n, 3)
        gyr = np.array([r[1] for r in self._imu_rows]).reshape(n, 3)
        ang = np.array([r[2] for r in self._imu_rows]).reshape(n, 3)
        return ImuTrace(
            t=np.arange(n) * dt,
            accel=acc,
            gyro=gyr,
            angles=ang,
            motor=np.array(self._motor_rows, dtype=np.float64),
            source="paddysim",
            meta={"seed": self.seed},
            wheels=self.wheel_channels(),
        )

    def wheel_channels(self) -> WheelChannels:
        """The wheel encoders' and current sensors' readings at every IMU sample so far
        (:func:`paddysim.physics.wheel_sensors.measure_wheels`; the noise from the seed's own
        stream, so the readings of a sample do not depend on when they are asked for)."""
        truth = self.wheel_truth()
        return measure_wheels(
            self.wheel_sensor_params,
            self.params.robot.motor,
            1.0 / self.imu_params.rate_hz,
            truth[:, 0:2],
            truth[:, 4:6],
            noise_rng(self.seed),
        )

    def latest_wheel_truth(self) -> FloatArray:
        """The wheels' true state at the newest IMU sample, (6,): angle (rad), speed (rad/s)
        and motor torque at the wheel (N m), left then right (a row of :meth:`wheel_truth`)."""
        rows = getattr(self, "_wheel_truth", None)
        if not rows:
            raise RuntimeError("call reset(seed) before latest_wheel_truth()")
        return rows[-1].copy()

    def wheel_truth(self) -> FloatArray:
        """The wheels' true state at every IMU sample so far, (N, 6): angle (rad, MuJoCo's
        joint angle), speed (rad/s) and motor torque at the wheel (N m), left then right
        for each (what the encoders and current sensors measure)."""
        return np.array(self._wheel_truth, dtype=np.float64).reshape(-1, len(_WHEEL_INPUTS))

    def ground_truth(self, *, decimate: int = 1) -> GroundTruthSeries:
        """Ground truth recorded every block (60 Hz by default), optionally decimated.

        Row 0 is the state at t = 0 (the reset sample); row k is at k blocks.
        """
        g = self._ground_truth_rows()[::decimate]
        c = self._gt_cols
        load = [
            np.abs(g[:, c[n]][:, _CONTACT_NORMAL]) for n in ("wheel_left_load", "wheel_right_load")
        ]
        return GroundTruthSeries(
            t=np.round(g[:, c["time"]][:, 0], 9),  # MuJoCo sums timesteps: drop the float dust
            pos=g[:, c["base_pos"]],
            quat=g[:, c["base_quat"]],
            linvel=g[:, c["base_linvel"]],
            angvel=g[:, c["base_angvel"]],
            ridge_force=-g[:, c["ridge_net"]][:, _CONTACT_FORCE],
            ridge_normal=g[:, c["ridge_normal"]][:, 0],
            buoyancy=g[:, c["buoyancy"]],
            drag=g[:, c["drag"]],
            wheel_load=np.stack(load, axis=1),
            motor=g[:, c["ctrl"]].mean(axis=1),
        )

    def _ground_truth_rows(self) -> FloatArray:
        """All ground-truth rows so far, (blocks, gt_width), built from the per-sample
        records in one vectorised pass (element-wise the per-block arithmetic)."""
        if not self._gt_raw:
            return np.zeros((0, self.gt_width))
        raw = np.concatenate(self._gt_raw, axis=0)
        rows = raw.shape[0]
        rc, gc = self._raw_cols, self._gt_cols
        gt = np.empty((rows, self.gt_width))
        gt[:, : gc["ridge_normal"].start] = raw[:, rc["gt"]]
        gt[:, gc["ridge_normal"]] = np.abs(raw[:, rc["slots"]]).sum(axis=1, keepdims=True)
        hydro = np.concatenate(self._gt_hydro, axis=0)
        gt[:, gc["buoyancy"]] = hydro[:, :3]
        gt[:, gc["drag"]] = hydro[:, 3:]
        gt[:, gc["ctrl"]] = np.repeat(np.array(self._gt_ctrl), self._gt_rows, axis=0)
        gt[:, gc["time"]] = np.concatenate(self._gt_times)[:, None]
        return gt

    def ridge_deformation(self) -> tuple[FloatArray, FloatArray]:
        """Permanent vertical and horizontal displacement of each ridge cell, m."""
        return self.ridge.plastic_displacement(self.data)

    # -- internals -----------------------------------------------------------------

    def _ridge_dofs(self) -> NDArray[np.int_]:
        m = self.model
        j = np.concatenate([self.ridge.z_joints, self.ridge.x_joints]).astype(int)
        return m.jnt_dofadr[j].astype(int)

    def _warning_count(self) -> int:
        return int(self._warnings.sum())

    def _advance(self, u: FloatArray) -> ImuSample:
        """Run one IMU period with wheel commands ``u`` (2,): the physics blocks, then the
        IMU inputs, the IMU sample and the per-sample records."""
        first = self.sample_index == 0
        raw, rot9, hydro, times = self._run_blocks(u, first)
        x = self._imu_inputs(raw, rot9, first)
        sample = self.imu.push_inputs(x, raw[-1, self._raw_cols["imu_quat"]].copy())
        self._record(sample, u, raw, hydro, times, first)
        return sample

    def _run_blocks(
        self, u: FloatArray, first: bool
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """The physics of one IMU period: per block hydro + mj_step + one bulk sensor read.

        Returns per block the bulk sensor row, the sensor site's rotation (world <- sensor,
        row-major 9), the net buoyancy and drag (6, N) and the block's end time (s).  The
        reset sample (``first``) reads the state at t = 0 once, with no time advance.
        Raises :class:`SimulationDiverged` on non-finite accelerations or MuJoCo warnings.
        """
        m, d = self.model, self.data
        nb = self.blocks_per_sample
        nstep = self.params.sim.substeps
        d.ctrl[self.scene.wheel_actuators] = u * self.params.robot.motor.no_load_speed
        raw = np.empty((nb, self._raw_idx.size))
        rot9 = np.empty((nb, 9))  # world <- sensor, row-major
        hydro = np.empty((nb, 6))
        times = np.empty(nb)
        apply_hydro, raw_idx, site = self.hydro.apply_into, self._raw_idx, self._imu_site
        flags = m.opt.disableflags
        flags_nosensor = flags | int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        for b in range(nb):
            apply_hydro(d, hydro[b])  # buoyancy (0:3) and drag (3:6) of this block
            if first:  # the reset sample: the state at t = 0, no time advance
                mujoco.mj_forward(m, d)
            else:
                # Sensors are only read after the block's last step, and no sensor feeds
                # back into the dynamics: skip computing them in the steps before it.
                if nstep > 1:
                    m.opt.disableflags = flags_nosensor
                    try:
                        mujoco.mj_step(m, d, nstep - 1)
                    finally:
                        m.opt.disableflags = flags
                mujoco.mj_step(m, d, 1)
                self.update_hardening(m, d, self.ridge_scale)
            np.take(d.sensordata, raw_idx, out=raw[b])
            rot9[b] = d.site_xmat[site]
            times[b] = d.time
            if first:  # one reading stands for the whole (zero-length) first block
                raw[1:] = raw[0]
                rot9[1:] = rot9[0]
                hydro[1:] = hydro[0]
                times[1:] = times[0]
                break
        if self._warning_count() > self._warn0 or not _all_finite(d.qacc):
            raise SimulationDiverged(self._divergence_reason())
        return raw, rot9, hydro, times

    def _imu_inputs(self, raw: FloatArray, rot9: FloatArray, first: bool) -> FloatArray:
        """The IMU model's noiseless inputs of the period's blocks, (nb, 6) [accel, gyro]
        in the sensor frame: the block-mean specific force (the site velocity's change over
        the block minus gravity; 0 + gravity at the reset sample) and the gyro rate."""
        nb = self.blocks_per_sample
        block = self.model.opt.timestep * self.params.sim.substeps
        rc = self._raw_cols
        x = self._imu_in
        if kernels.AVAILABLE:
            kernels.imu_inputs(
                raw,
                rc["imu_linvel"].start,
                rc["imu_gyro"].start,
                rot9,
                self._prev_site_vel,
                self._gravity,
                block,
                first,
                x,
            )
        else:
            vel = raw[:, rc["imu_linvel"]]
            prev = self._prev_vel_buf  # the site velocity one block earlier, per block
            prev[0] = self._prev_site_vel
            prev[1:] = vel[:-1]
            a_world = (vel - prev) / block if not first else np.zeros((nb, 3))
            self._prev_site_vel = vel[-1].copy()
            x[:, :3] = np.einsum("nji,nj->ni", rot9.reshape(nb, 3, 3), a_world - self._gravity)
            x[:, 3:] = raw[:, rc["imu_gyro"]]
        return x

    def _record(
        self,
        sample: ImuSample,
        u: FloatArray,
        raw: FloatArray,
        hydro: FloatArray,
        times: FloatArray,
        first: bool,
    ) -> None:
        """Keep what the trace, the wheel channels and the ground truth are built from."""
        self._wheel_truth.append(raw[-1, self._raw_cols["wheels"]].copy())  # latched with it
        self._imu_rows.append((sample.accel, sample.gyro, sample.angles))
        self._motor_rows.append(float(np.add.reduce(u)) / u.size)  # = np.mean(u), fewer calls
        rows = 1 if first else self.blocks_per_sample
        self._gt_raw.append(raw[:rows])
        self._gt_hydro.append(hydro[:rows])
        self._gt_times.append(times[:rows])
        self._gt_ctrl.append(u)  # the period's command, held over its ``rows`` blocks
        self._gt_rows.append(rows)
        self.sample_index += 1

    def _divergence_reason(self) -> str:
        names = [n for n in mujoco.mjtWarning.__members__ if n != "mjNWARNING"]
        hits = [
            f"{names[i] if i < len(names) else i} x{w.number}"
            for i, w in enumerate(self.data.warning)
            if w.number
        ]
        where = f"at t = {self.data.time:.3f} s"
        return f"simulation diverged {where}: " + (", ".join(hits) if hits else "non-finite state")
