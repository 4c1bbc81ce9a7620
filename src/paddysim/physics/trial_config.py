"""The configuration of one trial: the scene, the obstacle, the motor schedule, the sensors
and the randomisation (each part's fields and sources in :mod:`paddysim.physics.params`,
:mod:`paddysim.physics.imu` and :mod:`paddysim.physics.wheel_sensors`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any

from paddysim.physics.imu_params import ImuParams
from paddysim.physics.params import (
    MAX_RIDGE_HEIGHT_M,
    MOTOR_OFF_S,
    MOTOR_ON_S,
    ORIENTATIONS,
    TRIAL_DURATION_S,
    Orientation,
    Randomization,
    SceneParams,
)
from paddysim.physics.wheel_sensor_params import WheelSensorParams


@dataclass(frozen=True, kw_only=True)
class TrialConfig:
    """One trial: the scene, the obstacle, the motor profile, the IMU and the randomisation.

    The ridge height and orientation given here override ``scene.ridge``'s.
    """

    height_m: float = 0.0  # m, ridge height [paper: 0-60 mm]
    orientation: Orientation = "across"  # [design]
    duration_s: float = TRIAL_DURATION_S  # s [design]
    motor_on_s: float = MOTOR_ON_S  # s [design]
    motor_off_s: float = MOTOR_OFF_S  # s [design]
    motor_command: float = 1.0  # u_m while on, fraction of the no-load speed [paper: u_m = 1]
    # move motor-off and the trial's end by the run-up's extra drive time over the paper's
    # layout (paddysim.physics.runup.with_run_up), so that every trial drives about as long after
    # contact as the paper's does; False: the schedule above as given [design,
    # docs/sweeps.md "Run-up"]
    stretch_schedule: bool = True
    scene: SceneParams = field(default_factory=SceneParams)
    imu: ImuParams = field(default_factory=ImuParams)
    randomization: Randomization = field(default_factory=Randomization)
    # the wheel encoders and current sensors [design, docs/model.md "Wheel sensors"]
    wheel_sensors: WheelSensorParams = field(default_factory=WheelSensorParams)

    def __post_init__(self) -> None:
        if not (0.0 <= self.height_m <= MAX_RIDGE_HEIGHT_M):
            raise ValueError(
                f"ridge height must be in 0..{MAX_RIDGE_HEIGHT_M * 1e3:g} mm, "
                f"got {self.height_m * 1e3:g} mm"
            )
        if self.orientation not in ORIENTATIONS:
            raise ValueError(
                f"orientation must be one of {', '.join(ORIENTATIONS)}, got {self.orientation!r}"
            )
        if not self.duration_s > 0.0:
            raise ValueError(f"duration must be > 0 s, got {self.duration_s:g}")
        if not (0.0 <= self.motor_on_s <= self.motor_off_s):
            raise ValueError("motor times must satisfy 0 <= motor_on <= motor_off")

    @classmethod
    def for_duration(cls, duration_s: float | None, **kwargs: Any) -> TrialConfig:
        """A trial of ``duration_s`` with the standard motor schedule cut to fit it.

        The motor goes off at ``min(MOTOR_OFF_S, duration_s)`` and on at
        ``min(MOTOR_ON_S, off)`` (the clamp of ``paddysim simulate`` and the sweep), a
        fixed schedule (``stretch_schedule=False``).  ``None``: the full schedule (settle
        2 s, drive 18 s, 4 s to stop at the paper's run-up), stretched by the run-up.
        ``kwargs`` are the other TrialConfig fields.
        """
        if duration_s is None:
            return cls(**kwargs)
        motor_off = min(MOTOR_OFF_S, duration_s)
        return cls(
            duration_s=duration_s,
            motor_on_s=min(MOTOR_ON_S, motor_off),
            motor_off_s=motor_off,
            stretch_schedule=False,
            **kwargs,
        )

    def scene_params(self) -> SceneParams:
        """The scene with this trial's ridge height and orientation."""
        ridge = replace(self.scene.ridge, height=self.height_m, orientation=self.orientation)
        return replace(self.scene, ridge=ridge)

    def motor_at(self, t: float) -> float:
        """u_m at time t (s): ``motor_command`` while on, else 0."""
        return self.motor_command if self.motor_on_s <= t < self.motor_off_s else 0.0

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict of every parameter (for metadata records)."""
        return asdict(self)
