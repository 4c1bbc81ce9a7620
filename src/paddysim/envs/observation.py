"""The observation of ``paddysim/RidgeCrossing-v0``: layout, bounds, history, detector
features and wheel channels.

One per-sample vector per IMU sample: the IMU rows (accel, gyro, fused roll and pitch, the
applied commands), the optional detector features (:mod:`paddysim.envs.features`) and the
optional wheel channels (:class:`paddysim.physics.wheel_sensors.WheelSensorStream`); the
observation is the last ``history`` of them, oldest first.  :data:`OBSERVATION_DOC` is the
"Observation Space" section of the env's docstring.  Frames: the IMU's sensor frame
X'-Y'-Z'.  Units SI (m/s^2, rad/s, rad, A; commands as a fraction of the no-load speed).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from paddysim.envs.features import N_FEATURES, RISK_PROFILE, DetectorFeatures, feature_bounds
from paddysim.envs.params import RidgeCrossingParams
from paddysim.physics.imu import ImuParams, ImuSample
from paddysim.physics.params import MotorParams
from paddysim.physics.simulator import Simulator
from paddysim.physics.wheel_sensors import WheelSensorParams, WheelSensorStream

FloatArray = NDArray[np.float64]

#: Observation layout of one sample (indices into a per-sample vector; with ``history=K``
#: the observation is K such vectors, oldest first).
OBS_ACCEL = slice(0, 3)  # specific force X'Y'Z', m/s^2
OBS_GYRO = slice(3, 6)  # angular rate X'Y'Z', rad/s
OBS_ROLL = 6  # fused roll, rad
OBS_PITCH = 7  # fused pitch, rad (> 0 nose down)
OBS_COMMAND = slice(8, 10)  # last wheel commands (left, right), -
OBS_DETECTOR = slice(10, 16)  # optional detector features (see OBSERVATION_DOC)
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

#: The "Observation Space" section of ``RidgeCrossingEnv.__doc__``.
OBSERVATION_DOC = """\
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
Row 15 (docs/risk.md): the newest estimate of :class:`detector.assessment.risk.OnlineRisk` (the
``paddysim`` detector profile's risk model), fed the detections of the profile's
default online method, which decides within about a second of contact; -1 before the
first estimate, and always -1 when the profile has no risk model.
``info["p_stranded"]`` holds the same estimate (None before the first) and
``info["t_risk"]`` the time it was made, s of control.
(***) only with ``proprioception=True`` (docs/env.md "Proprioception: wheel encoders and
motor current"), after the detector features when
those are on, else after row 9 (``sample_layout`` gives the slices): each wheel's
quadrature encoder speed (count difference over the sample, 0 at the simulator's reset
sample) and its motor current, A (:class:`paddysim.physics.wheel_sensors.WheelSensorParams`,
the ``wheel_sensors`` argument: 12 counts per motor revolution behind a 1000:1 gearbox,
0.0105 rad/s per count and sample; current = load torque / k_t plus 5 % of the 1.5 A
stall current of noise), sampled with the IMU: the same readings as the trial's
``/joint_states``.  Bounds: +-2 x the motors' no-load speed and +-2 x the stall
current (defaults shown), clipped there.  With the detector features on, the risk row
(15) passes the wheel channels to the profile's risk estimator when its ``push``
takes a ``wheels`` keyword (the plug-in convention); an IMU-only model ignores them."""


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


#: Rows of the detector features, in order (:data:`OBSERVATION_DOC` rows 10-15).
DETECTOR_FIELDS = ("a_x_hat", "beta_hat", "a_x_power", "beta_power", "paper_flag", "p_stranded")


def observation_structure(*, detector_features: bool, proprioception: bool) -> dict[str, int]:
    """The sizes of the fields of one per-sample vector, in order (Gymnasium MuJoCo v5's
    ``observation_structure`` convention: the sizes sum to the sample's length; an
    observation is ``history`` such samples, oldest first)."""
    out = {"accel": 3, "gyro": 3, "roll": 1, "pitch": 1, "command": 2}
    if detector_features:
        out.update(dict.fromkeys(DETECTOR_FIELDS, 1))
    if proprioception:
        out.update({"wheel_speed": 2, "wheel_current": 2})
    return out


def observation_slices(
    structure: dict[str, int], history: int, sample: int = -1
) -> dict[str, slice]:
    """Where each field of ``structure`` sits in the flat observation for sample ``sample``
    of the ``history`` (0 the oldest, -1 the newest); IndexError outside the history."""
    if not -history <= sample < history:
        raise IndexError(f"sample {sample} is outside a history of {history}")
    width = sum(structure.values())
    k = (sample % history) * width
    out = {}
    for name, size in structure.items():
        out[name] = slice(k, k + size)
        k += size
    return out


def wheel_bounds(motor: MotorParams, wheel_sensors: WheelSensorParams) -> FloatArray:
    """Upper bounds of the 4 wheel rows (speed rad/s, current A; the lower are -these)."""
    v = WHEEL_SPEED_BOUND * motor.no_load_speed
    i = WHEEL_CURRENT_BOUND * wheel_sensors.stall_current
    return np.array([v, v, i, i], dtype=np.float64)


def sample_bounds(
    imu: ImuParams,
    wheel_hi: FloatArray,
    *,
    detector_features: bool,
    proprioception: bool,
) -> tuple[FloatArray, FloatArray]:
    """Bounds of one per-sample vector (:data:`OBSERVATION_DOC`'s table): the IMU's full
    scales, the detector features' bounds, the wheel rows' ``-wheel_hi..wheel_hi``."""
    roll = min(math.pi, imu.angle_full_scale)
    pitch = min(math.pi / 2, imu.angle_full_scale)
    high = [imu.accel_full_scale] * 3 + [imu.gyro_full_scale] * 3 + [roll, pitch, 1.0, 1.0]
    low = [-v for v in high]
    lo, hi = np.array(low, dtype=np.float64), np.array(high, dtype=np.float64)
    if detector_features:
        f_lo, f_hi = feature_bounds(imu.accel_full_scale)
        lo, hi = np.concatenate([lo, f_lo]), np.concatenate([hi, f_hi])
    if proprioception:
        lo, hi = np.concatenate([lo, -wheel_hi]), np.concatenate([hi, wheel_hi])
    return lo, hi


def load_risk_profile(*, wheels: bool) -> Any:
    """The detector profile of the risk row (:data:`~paddysim.envs.features.RISK_PROFILE`),
    or None when it has no risk model (for samples with the wheel channels when
    ``wheels``)."""
    from detector.profiles import load_profile

    profile = load_profile(RISK_PROFILE)
    has_model = profile.risk_model(has_wheels=wheels) is not None
    return profile if has_model else None


#: ``Observer``'s risk profile before its first use.
_NOT_LOADED = object()


class Observer:
    """The observation stream of one env: a per-episode history of per-sample vectors.

    Args:
        params: the task parameters (``history``, ``detector_features``,
            ``detector_wavelet``, ``proprioception``).
        dt: IMU sample interval, s (one env step).
        imu: the IMU model (the bounds' full scales).
        motor: the wheel motors (the wheel speed bound).
        wheel_sensors: the wheel encoders and current sensors (their stream and bound).
    """

    def __init__(
        self,
        params: RidgeCrossingParams,
        dt: float,
        imu: ImuParams,
        motor: MotorParams,
        wheel_sensors: WheelSensorParams,
    ) -> None:
        self.params = params
        self.dt = dt
        self.imu = imu
        self.motor = motor
        self.wheel_sensors = wheel_sensors
        self.wheel_hi = wheel_bounds(motor, wheel_sensors)
        lo, hi = sample_bounds(
            imu,
            self.wheel_hi,
            detector_features=params.detector_features,
            proprioception=params.proprioception,
        )
        #: ``Box`` of the observation: ``history`` per-sample vectors.
        self.space = spaces.Box(
            np.tile(lo, params.history), np.tile(hi, params.history), dtype=np.float64
        )
        self.features: DetectorFeatures | None = None
        self.wheels: WheelSensorStream | None = None
        self._frames: deque[FloatArray] = deque(maxlen=params.history)
        self._profile: Any = _NOT_LOADED

    def risk_profile(self) -> Any:
        """The detector profile of the risk row, loaded once (None without a risk model)."""
        if self._profile is _NOT_LOADED:
            self._profile = load_risk_profile(wheels=self.params.proprioception)
        return self._profile

    def start(self, t0: float, sim_seed: int) -> None:
        """Begin an episode: fresh detector features (``t0``: s since the simulator's
        reset of the episode's t = 0), a wheel stream seeded ``sim_seed``, no history."""
        p = self.params
        self.features = (
            DetectorFeatures(
                self.dt,
                p.detector_wavelet,
                self.imu.accel_full_scale,
                t0,
                risk_profile=self.risk_profile(),
                wheels=p.proprioception,
            )
            if p.detector_features
            else None
        )
        self.wheels = (
            WheelSensorStream(self.wheel_sensors, self.motor, self.dt, sim_seed)
            if p.proprioception
            else None
        )
        self._frames = deque(maxlen=p.history)

    def push(self, sim: Simulator, sample: ImuSample, u: FloatArray) -> None:
        """Feed one sample of ``sim`` (taken with the applied commands ``u``) to the
        detector features and append its vector to the history."""
        feats = self.features
        parts = [sample.accel, sample.gyro, sample.angles[:2], u]
        reading: tuple[FloatArray, FloatArray] | None = None
        wheels: tuple[float, float, float, float] | None = None
        if self.wheels is not None:
            truth = sim.latest_wheel_truth()  # angle, speed, torque; left then right
            reading = self.wheels.push(truth[0:2], truth[4:6])
            effort = reading[1] * self.wheels.torque_constant  # N m, the plug-in convention
            wheels = (
                float(reading[0][0]),
                float(reading[0][1]),
                float(effort[0]),
                float(effort[1]),
            )
        if feats is not None:
            t = (sim.sample_index - 1) * self.dt  # s since the simulator's reset
            if wheels is None:
                feats.push(t, sample.accel, sample.gyro, float(np.mean(u)))
            else:
                feats.push(t, sample.accel, sample.gyro, float(np.mean(u)), wheels)
            parts.append(feats.values)
        if reading is not None:
            w_hi = self.wheel_hi
            parts.append(np.clip(np.concatenate(reading), -w_hi, w_hi))
        self._frames.append(np.concatenate(parts).astype(np.float64))

    def observation(self) -> FloatArray:
        """The last ``history`` sample vectors, oldest first (the settle's first repeated
        when the history is longer than the settle)."""
        frames = list(self._frames)
        pad = [frames[0]] * (self.params.history - len(frames))
        return np.concatenate(pad + frames)
