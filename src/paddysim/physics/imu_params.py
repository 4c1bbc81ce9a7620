"""The parameters of the HWT905-TTL (MPU-9250) IMU model (:mod:`paddysim.physics.imu`),
in a module of their own that imports neither numpy nor SciPy: a trial's configuration
(:class:`paddysim.physics.trial_config.TrialConfig`) and the physics fingerprint are built
without the model's numerics."""

from __future__ import annotations

import math
from dataclasses import dataclass

from detector.sensor import (
    HWT905_ACCEL_RANGE_G,
    HWT905_GYRO_RANGE_DPS,
    IMU_RATE_HZ,
    STANDARD_GRAVITY,
)

#: Standard gravity, m/s^2 (CGPM 1901; one home: ``detector.sensor.STANDARD_GRAVITY``).
STANDARD_GRAVITY_MPS2 = STANDARD_GRAVITY

#: Signed 16-bit output registers: counts span [-ADC_HALF_RANGE, ADC_HALF_RANGE - 1].
ADC_HALF_RANGE = 32768

#: Highest band-limit filter order (the transfer-function form stays well conditioned).
MAX_FILTER_ORDER = 4


@dataclass(frozen=True, kw_only=True)
class ImuParams:
    """Parameters of the HWT905-TTL (MPU-9250) model; SI units."""

    # Output sample rate, Hz (paper sec. 2.2: dt = 0.05 s; detector.sensor).
    rate_hz: float = IMU_RATE_HZ
    # Noiseless input samples per output sample (simulator: 16.7 ms blocks, 60 Hz input;
    # the 20 Hz band-limit stays below the 30 Hz input Nyquist frequency).
    oversample: int = 3
    # Accelerometer white-noise density, m/s^2/sqrt(Hz) (MPU-9250 datasheet PS-MPU-9250A-01,
    # "noise power spectral density" 300 ug/sqrt(Hz)).
    accel_noise_density: float = 300e-6 * STANDARD_GRAVITY_MPS2
    # Gyro white-noise density, rad/s/sqrt(Hz) (MPU-9250 datasheet: 0.01 deg/s/sqrt(Hz)).
    gyro_noise_density: float = math.radians(0.01)
    # Residual accelerometer turn-on bias std per axis, m/s^2 (choice: the datasheet's
    # +-60 mg zero-g offset is before calibration; the HWT905 is level-calibrated and
    # claims 0.05 deg static roll/pitch accuracy, i.e. a bias <= g sin(0.05 deg) = 0.9 mg:
    # 1 mg).
    accel_bias_std: float = 1e-3 * STANDARD_GRAVITY_MPS2
    # Residual gyro turn-on bias std per axis, rad/s (choice: the HWT905's automatic gyro
    # calibration at rest leaves less than one LSB, 0.061 deg/s; 0.05 deg/s).
    gyro_bias_std: float = math.radians(0.05)
    # Accelerometer bias random walk, m/s^2/sqrt(s) (choice: Allan-deviation values
    # typical of MPU-6000/9250-class parts in VIO calibrations, 1e-4 .. 1e-3; the low end,
    # the HWT905 being temperature-compensated: 0.4 mg drift over an 18 s trial at most).
    accel_bias_rw: float = 1e-4
    # Gyro bias random walk, rad/s/sqrt(s) (choice: same sources, 1e-5 .. 1e-4; 2e-5).
    gyro_bias_rw: float = 2e-5
    # Band-limit (-3 dB) of the digital low-pass, Hz (WitMotion standard protocol,
    # BANDWIDTH register 0x1F, which selects the MPU-9250 DLPF (5..460 Hz); 20 Hz taken as
    # its default: the register table found does not state the default, so unconfirmed).
    bandwidth_hz: float = 20.0
    # Order of the Butterworth band-limit filter (choice: 2nd order, like the MPU's DLPF).
    filter_order: int = 2
    # Accelerometer full scale, m/s^2 (HWT905 range +-16 g, detector.sensor).
    accel_full_scale: float = HWT905_ACCEL_RANGE_G * STANDARD_GRAVITY_MPS2
    # Gyro full scale, rad/s (HWT905 range +-2000 deg/s, detector.sensor).
    gyro_full_scale: float = math.radians(HWT905_GYRO_RANGE_DPS)
    # Angle full scale, rad (HWT905 protocol: angle = count / 32768 * 180 deg).
    angle_full_scale: float = math.pi
    # Roll/pitch white-noise std, rad (HWT905 datasheet: 0.05 deg static accuracy; the
    # dynamic figure, about 0.1 deg, is not modelled separately; values as recalled, the
    # datasheet's specification table was not retrievable here).
    roll_pitch_noise_std: float = math.radians(0.05)
    # Yaw turn-on offset std, rad (HWT905 datasheet: Z-axis accuracy 1 deg).
    yaw_offset_std: float = math.radians(1.0)
    # Yaw random walk, rad/sqrt(s) (choice: 0.05 deg/sqrt(s), 0.2 deg over an 18 s trial,
    # inside the datasheet's 1 deg).
    yaw_rw: float = math.radians(0.05)
    # Round to the 16-bit output registers (False: report the unquantised values, for
    # tests of the noise model only).
    quantise: bool = True

    def __post_init__(self) -> None:
        if not self.rate_hz > 0.0:
            raise ValueError(f"ImuParams.rate_hz must be > 0, got {self.rate_hz}")
        if not isinstance(self.oversample, int) or self.oversample < 1:
            raise ValueError(f"ImuParams.oversample must be an int >= 1, got {self.oversample}")
        nyquist = 0.5 * self.input_rate_hz
        if not 0.0 < self.bandwidth_hz < nyquist:
            raise ValueError(
                f"ImuParams.bandwidth_hz must be in (0, {nyquist}) Hz (input Nyquist), "
                f"got {self.bandwidth_hz}"
            )
        if not 1 <= self.filter_order <= MAX_FILTER_ORDER:
            raise ValueError(
                f"ImuParams.filter_order must be in 1..{MAX_FILTER_ORDER}, got {self.filter_order}"
            )
        for name in (
            "accel_noise_density",
            "gyro_noise_density",
            "accel_bias_std",
            "gyro_bias_std",
            "accel_bias_rw",
            "gyro_bias_rw",
            "roll_pitch_noise_std",
            "yaw_offset_std",
            "yaw_rw",
        ):
            if getattr(self, name) < 0.0:
                raise ValueError(f"ImuParams.{name} must be >= 0, got {getattr(self, name)}")
        for name in ("accel_full_scale", "gyro_full_scale", "angle_full_scale"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"ImuParams.{name} must be > 0, got {getattr(self, name)}")

    @property
    def input_rate_hz(self) -> float:
        """Rate of the noiseless input readings, Hz (``rate_hz * oversample``)."""
        return self.rate_hz * self.oversample

    @property
    def dt_s(self) -> float:
        """Output sample interval, s."""
        return 1.0 / self.rate_hz

    @property
    def accel_lsb(self) -> float:
        """Accelerometer quantisation step, m/s^2 (full scale / 32768)."""
        return self.accel_full_scale / ADC_HALF_RANGE

    @property
    def gyro_lsb(self) -> float:
        """Gyro quantisation step, rad/s (full scale / 32768)."""
        return self.gyro_full_scale / ADC_HALF_RANGE

    @property
    def angle_lsb(self) -> float:
        """Angle quantisation step, rad (full scale / 32768)."""
        return self.angle_full_scale / ADC_HALF_RANGE
