"""The parameters of the simulated wheel sensors (:mod:`paddysim.physics.wheel_sensors`),
in a module of their own that imports no numpy: a trial's configuration and the physics
fingerprint are built without the sensors' numerics."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class WheelSensorParams:
    """The wheel encoders and current sensors (one of each per wheel); sources in
    docs/model.md ("Wheel sensors")."""

    # counts per motor-shaft revolution, both edges of both channels of a magnetic
    # quadrature encoder on a micro gear motor's rear shaft [sheet]
    counts_per_rev: int = 12
    # motor revolutions per wheel revolution: a 12.9 rpm output (MotorParams.no_load_speed)
    # from a small DC motor's ~13000 rpm no-load speed [est]
    gear_ratio: float = 1000.0
    # A, stall current of the motor at its supply voltage (sets k_t = stall torque /
    # stall current; the effort's noise in N m does not depend on it) [est]
    stall_current: float = 1.5
    # std of the current noise as a fraction of the stall current (shunt amplifier noise,
    # PWM ripple after the driver's filter) [design, docs/model.md "Wheel sensors"]
    current_noise: float = 0.05
    # per-trial sensor errors, left and right: offset as a fraction of the stall current
    # and gain factor; (0, 0) and (1, 1) nominally, set by the perturbed physics
    # (PerturbationRanges.current_offset / current_gain) [design, docs/sweeps.md
    # "Perturbed physics"]
    current_offset: tuple[float, float] = (0.0, 0.0)
    current_gain: tuple[float, float] = (1.0, 1.0)

    def __post_init__(self) -> None:
        if int(self.counts_per_rev) != self.counts_per_rev or self.counts_per_rev < 1:
            raise ValueError(
                f"counts_per_rev must be a whole number >= 1, got {self.counts_per_rev}"
            )
        for name in ("gear_ratio", "stall_current"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        if not (math.isfinite(self.current_noise) and self.current_noise >= 0.0):
            raise ValueError(f"current_noise must be finite and >= 0, got {self.current_noise}")

    @property
    def resolution(self) -> float:
        """Encoder resolution at the wheel, rad per count."""
        return 2.0 * math.pi / (self.counts_per_rev * self.gear_ratio)
