"""The robot's IMU, a WitMotion HWT905-TTL (MPU-9250): its output rate and its measurement
ranges, the one home of these facts for the readers, the detector and the simulator's
sensor model (:mod:`paddysim.physics.imu`)."""

from __future__ import annotations

#: Standard gravity, m/s^2 (CGPM 1901; the unit "g" of the datasheets).
STANDARD_GRAVITY = 9.80665

#: Output rate, Hz: the paper's sample interval dt = 0.05 s (sec. 2.2); the rate the
#: detector's thresholds were tuned at, the simulator's IMU rate and the default rate of
#: the binary readers.
IMU_RATE_HZ = 20.0
#: HWT905 measurement ranges (datasheet): accelerometer +-16 g, gyro +-2000 deg/s.
HWT905_ACCEL_RANGE_G = 16.0
HWT905_GYRO_RANGE_DPS = 2000.0
