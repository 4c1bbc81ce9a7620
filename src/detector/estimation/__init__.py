"""Estimation: the robot model of the collision-force estimator and its filters.

:mod:`~detector.estimation.model` (dynamics f, observation h, Jacobians),
:mod:`~detector.estimation.ekf` (the continuous-discrete EKF),
:mod:`~detector.estimation.speed_ekf` (the wheel encoders as a speed measurement),
:mod:`~detector.estimation.identify` (maximum-likelihood identification of the model),
:mod:`~detector.estimation.sensor_correction` (a profile's fitted IMU correction) and
:mod:`~detector.estimation.synthetic` (traces drawn from the model, for tests and
benchmarks).
"""
