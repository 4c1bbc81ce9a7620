"""Typed parameters of a paddysim scene, one dataclass per concept, each field with its source.

Units are SI (m, kg, s, N, rad) unless a field name says otherwise.  User-facing tools take
ridge heights in mm and convert at the edge.

Sources are tagged in the field comments:
  [paper]  Kameyama & Iizuka, sec. 2.1 (the tank experiment);
  [design] the project's reconstruction of the experiment (docs/model.md);
  [sheet]  a datasheet or handbook value;
  [est]    an engineering estimate for a quantity the paper does not give (reason in docs/model.md);
  [cal]    calibrated in paddysim against the paper's observations (method in docs/calibration.md).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, is_dataclass, replace
from typing import Any, Literal, get_args

#: Ridge orientation: "across" (the 350 mm side spans the path) or "along" [design].
Orientation = Literal["across", "along"]
#: The orientations, in the order of ``Orientation`` (the one home of these names).
ORIENTATIONS: tuple[str, ...] = get_args(Orientation)
#: Largest ridge height accepted, m: the paper's mold is 100 mm wide, its heights reach
#: 60 mm and the robot strands from 55 mm, so 100 mm is far past stranding [design].
MAX_RIDGE_HEIGHT_M = 0.10
#: Trial schedule: settle 0-2 s, drive 2-20 s, stop to 24 s [design; drive time cal].  The
#: paper does not state how long the motor ran; the design notes' 12 s left 11 of 15
#: trials at 50 mm (three sweep seeds) still crawling over the ridge at motor-off, neither
#: stranded nor cleared, where the paper's outcomes are binary.  18 s decides all 100
#: trials at 30-60 mm of four sweep seeds (0 undecided) and keeps the paper preset's
#: stranding bands 0/0/0/3/5/5 (docs/calibration.md, "Drive time").
TRIAL_DURATION_S = 24.0
MOTOR_ON_S = 2.0
MOTOR_OFF_S = 20.0
#: m, the paper's layout: front of the robot to the ridge's near face [design]
PAPER_RUN_UP_M = 0.30
#: m, the range a run-up is drawn from (uniform) when it is drawn: from a contact about
#: 1 s after motor start to one about 9 s after it, so that the contact time after motor
#: start tells a detector little (a clock alarming at the median delay finds under 20 %
#: of the collisions within the hit window); the tank holds the longest [design,
#: docs/sweeps.md "Run-up"]
RUN_UP_RANGE_M = (0.10, 0.80)
#: m/s, the robot's mean forward speed in free water at u_m = 1 (mean speed before contact
#: of the paper preset, 0.086-0.092 m/s): the drive time a run-up adds [cal]
DRIVE_SPEED_MPS = 0.09


def check_run_up_range(run_up_range: tuple[float, float]) -> tuple[float, float]:
    """``(low, high)`` run-up range in m as floats; ValueError unless 0 <= low <= high."""
    lo, hi = (float(v) for v in run_up_range)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi):
        raise ValueError(f"run-up range must satisfy 0 <= low <= high m, got {run_up_range!r}")
    return lo, hi


@dataclass(frozen=True, kw_only=True)
class WaterParams:
    """Water in the tank and its drag on submerged robot parts."""

    depth: float = 0.050  # m, water above the bed surface [paper]
    density: float = 997.0  # kg/m^3, fresh water at 25 C [sheet]
    drag_coefficient: float = (
        1.1  # -, flat-faced bluff box, Hoerner "Fluid-Dynamic Drag" ch. 3 [sheet]
    )
    linear_drag: float = (
        2.0  # N s/m per m^2 of submerged face, laminar skin friction/wave damping [est]
    )
    floats_only: bool = False  # compute displacement of the floats only (ignore hull and wheels)


@dataclass(frozen=True, kw_only=True)
class BedParams:
    """The glass-bead bed (mud substitute) under the water: a soft contact surface."""

    friction: float = (
        0.9  # -, wet glass beads against rubber-like lobes; lobes also interlock [cal]
    )
    # MuJoCo soft contact: time constant (s) and damping ratio; solimp sets the penetration
    # at which the full stiffness is reached (wheels sink a few mm) [cal]
    solref: tuple[float, float] = (0.03, 1.0)
    solimp: tuple[float, float, float] = (0.6, 0.95, 0.008)


@dataclass(frozen=True, kw_only=True)
class MotorParams:
    """DC gear motors driving the wheels (a velocity servo with a torque limit = stall torque)."""

    no_load_speed: float = (
        1.35  # rad/s at u_m = 1 (12.9 rpm; the paper's ~10 rpm is under load) [cal]
    )
    stall_torque: float = 2.0  # N m per wheel [est: small 12 V gear motor class]
    armature: float = 0.005  # kg m^2, reflected rotor inertia through the gearbox [est]
    gear_damping: float = 0.02  # N m s/rad, gearbox viscous loss [est]
    # Static friction of the gearbox, N m at the wheel: a high-ratio gear motor is not
    # back-drivable by the robot's weight on a lobe (up to ~0.35 N m) [est]
    gear_friction: float = 0.35


@dataclass(frozen=True, kw_only=True)
class FloatShape:
    """The two floats' outline and how their collision geometry is built (base_link frame).

    Each float is a pontoon 85 x 240 x 70 mm, bottom 20 mm above the bed [paper sec. 2.1:
    clearance]; forward end a quarter round of radius 50 mm tangent to the bottom, aft end
    a half round of radius 35 mm, joined by a thin full-height core [design:
    docs/calibration.md "float bows"].  ``models/robot.xml`` holds the same outline as a
    display mesh and cylinder; ``collision`` says which geometry touches the world:

    * ``"mesh"``: the 30-vertex convex bow mesh and the stern cylinder (general convex
      collision, MuJoCo's ``ccd``);
    * ``"primitives"``: boxes only (MuJoCo's analytic box-box and box-plane pairs): each
      round end is a polygon of facet boxes whose interior vertices lie on the circle of
      radius ``2 r / (1 + cos(step / 2))``, so the outline is within ``+-r (1 - cos(step /
      2)) / (1 + cos(step / 2))`` of the round (0.05 mm for the bow, 0.27 mm for the stern),
      the end vertices on the round itself [design: docs/notes/calibration.md "The floats
      from boxes (cheap contacts)"].
    """

    # [design: boxes meet the first-contact step-cost target that the mesh misses (1.07x
    # against 1.95x free water), docs/notes/calibration.md "The floats from boxes"]
    collision: Literal["mesh", "primitives"] = "primitives"
    half_width: float = 0.12  # m, half the float's 240 mm width (y) [paper]
    bottom_z: float = -0.065  # m, float bottom below base_link (20 mm above the bed) [paper]
    top_z: float = 0.005  # m, float top [design: 70 mm tall]
    front_core_x: float = 0.1325  # m, the front float's core (bow and stern centres) [design]
    rear_core_x: float = -0.1475  # m, the rear float's core [design]
    bow_radius: float = 0.050  # m, forward quarter round, tangent to the bottom [design]
    stern_radius: float = 0.035  # m, aft half round, centred at mid-height [design]
    bow_facets: int = 12  # facet boxes over the bow's 90 deg (7.5 deg each) [design]
    stern_facets: int = 9  # facet boxes over the stern's 180 deg (20 deg each) [design]
    facet_depth: float = 0.02  # m, how far each facet box reaches inward [design]
    # the 15 mm core box collides too ("primitives" only).  The two rounds meet tangent at
    # the float's bottom and top, so they cover the float without it; the core's edges
    # stand 0.57 mm (bow side) and 0.81 mm (stern side) proud of the rounds, a keel that
    # made the 50 mm outcome turn on +-0.2 mm of bow position; off: mass only [design,
    # docs/notes/calibration.md "The knife edge is the floats' core edges"]
    core_collides: bool = False


@dataclass(frozen=True, kw_only=True)
class RobotParams:
    """The float robot; geometry and masses are in models/robot.xml (sources there)."""

    mass: float = 3.45  # kg, total [paper]; the MJCF part masses are scaled to this total
    # -, lobe-bed tangential friction (lobes interlock with beads) [cal]
    wheel_friction: float = 0.9
    # -, the floats (smooth polymer) sliding on wet, loose glass beads: wet polymer-glass
    # sliding friction is 0.2-0.4, loose beads under the float roll [cal: 0.25 within that
    # range, docs/calibration.md].  The floats have contact priority (models/robot.xml), so
    # their float-bed and float-ridge contacts use this value; the hull, deck and motor box
    # get it too, but for them MuJoCo takes the larger of the two geoms' friction
    float_friction: float = 0.25
    motor: MotorParams = field(default_factory=MotorParams)
    start_x: float = 0.40  # m, base_link x at start (tank start wall at x = 0) [design]
    # rad, the IMU's mounting roll and pitch on the deck (0: axes aligned with base_link,
    # paper Fig. 3) [design]; set by the perturbed physics (PerturbationRanges.imu_tilt)
    imu_tilt: tuple[float, float] = (0.0, 0.0)
    floats: FloatShape = field(default_factory=FloatShape)


@dataclass(frozen=True, kw_only=True)
class RidgeParams:
    """The soft obstacle: glass beads packed in a 100 x 350 mm mold, mold removed [paper].

    Built as a grid of cells, each a body on a vertical (compaction) and a horizontal
    (bulldozing) slide joint with an elastic-perfectly-plastic spring (MuJoCo 4
    ``springyield``) and damping; the cells' yield force hardens with compaction
    (Bekker-like).  See docs/model.md.
    """

    height: float = 0.0  # m, ridge height h [paper: 0, 30, 40, 50, 55, 60 mm]
    orientation: Orientation = "across"  # "across": the 350 mm side spans the path [design]
    length_along: float = 0.100  # m, mold side along the direction of travel (across) [paper]
    length_across: float = 0.350  # m, mold side across the path (across) [paper]
    # m, from the front of the robot to the ridge's near face; the trial's value (fixed, or
    # drawn per trial within ``Randomization.run_up_range``) [design]
    run_up: float = PAPER_RUN_UP_M
    # m, cell pitch in both horizontal directions [design: 15-25 mm; cal: 20 mm with the
    # smooth floats, the 50 mm stranding rate 0.45 at 20 mm against 0.28 at 25 mm,
    # calibration block 72000, docs/notes/calibration.md "Physics round"]
    cell_size: float = 0.020
    # Vertical (compaction) spring of each cell: force per cell = stiffness * elastic part,
    # elastic part limited to +- yield_vertical (then it flows plastically).
    # N/m per cell: the elastic part is numerical (the flow is what matters); chosen so
    # that timestep * k / damping = 1.53 < 2, the stability limit of the explicit spring
    # with implicit damping at the 8.33 ms step (1500 N/m gave 2.08: the cells chattered
    # at their yield force and the ridge flowed too easily) [cal]
    stiffness_vertical: float = 1100.0
    # m, elastic range (yield force = k * yield): 0.858 N per 20 x 19.4 mm cell = 2.2 kPa
    # (a loose, freshly demolded top), hardening to 9 kPa at the largest compaction;
    # surface bearing capacity of loose submerged beads 0.9-4.4 kPa [cal: 0.78 mm with the
    # smooth box floats, calibration block 72000, docs/calibration.md; before: 0.68 mm with 25 mm
    # cells and the core's keel at the 8.33 ms step, 0.45 mm at 5.56 ms and 0.4 mm at
    # 2 ms (k 1500 N/m); docs/calibration.md]
    yield_vertical: float = 0.00078
    damping_vertical: float = 6.0  # N s/m per cell, viscous flow of saturated beads [cal]
    stiffness_horizontal: float = 1100.0  # N/m per cell [cal: as stiffness_vertical]
    yield_horizontal: float = 0.00068  # m [cal: as yield_vertical]
    damping_horizontal: float = 6.0  # N s/m per cell [cal]
    # Hardening: yield force multiplied by (1 + hardening * plastic compaction / height)
    # (Bekker-type pressure-sinkage growth, as in Chrono's SCM terrain) [cal]
    hardening: float = 4.0  # [cal: 4.0 at the 5.56 ms step, 3.5 at 2 ms]
    # Hardening of the horizontal (bulldozing) yield force with plastic push, same form.
    # 0: a bulldozed column flows at a constant force (no Bekker hardening in shear); the
    # resistance still grows as more cells are engaged ahead of the float; 1.0: the
    # bulldozed column stiffens as it is pushed, which with 20 mm cells brings the 50 mm
    # stranding rate to the paper's (0.51 [0.41, 0.61] of 100 trials; 2.0 and 3.0 give no
    # more at 25 mm: 0.42, 0.37) [cal: calibration block 72000, docs/notes/calibration.md "Adopted"]
    hardening_horizontal: float = 1.0
    max_compaction: float = 0.8  # -, largest vertical plastic compaction as a fraction of h [est]
    # -, the cells' own friction; the effective value of a contact is the larger of the two
    # geoms' (robot lobes 0.9; hull, deck, motor box 0.25) except for the floats, whose
    # contact priority makes their own value act; kept <= float_friction so that it acts [cal]
    friction: float = 0.2
    # kg/m^3 of packed glass beads; cell mass = density x volume, its weight compensated
    # (the column's strength carries it) [sheet: soda-lime glass 2500 kg/m^3 at ~60 % packing]
    bulk_density: float = 1500.0
    rigid: bool = False  # True: a rigid, fixed ridge of the same shape (comparison case)


@dataclass(frozen=True, kw_only=True)
class TankParams:
    """The acrylic water tank."""

    # m along travel; the paper's tank is 1.2 m, lengthened so that a robot driving the
    # whole motor-on time (18 s, stretched by the longest drawn run-up, 0.80 m, to 23.6 s;
    # +15 % motor speed: about 2.45 m of travel) in free water stops with its front near
    # 3.0 m, short of the end wall; the length leaves the traces of a shorter tank
    # bit-identical [design, docs/sweeps.md "Run-up"]
    length: float = 3.2
    width: float = 0.60  # m [paper]
    wall_height: float = 0.15  # m of wall modelled above the bed (collision only) [est]


@dataclass(frozen=True, kw_only=True)
class SimParams:
    """Numerical settings."""

    # s, physics step: 1/120 s = 8.33 ms, 6 steps per 50 ms IMU period.  Stable with margin:
    # a ridge cell's spring is explicit but its damping implicit (``implicitfast``), which
    # is stable for dt k / c < 2 (here 1.53 for any cell mass, RidgeParams); every contact
    # time constant (bed 30 ms, MuJoCo's default 20 ms) is above 2 dt.  Chosen for speed
    # (2 ms, then 5.56 ms, then 8.33 ms); the ridge was re-calibrated at each step,
    # docs/notes/calibration.md "Re-calibration for the faster step" [cal]
    timestep: float = 0.05 / 6
    # physics steps per hydrodynamics/sensor update (16.7 ms, 60 Hz: 44x the pitch
    # frequency); the IMU model's oversample must equal 0.05 s / (timestep * substeps) = 3
    # (its 20 Hz band-limit needs inputs above 40 Hz) [est]
    substeps: int = 2


@dataclass(frozen=True, kw_only=True)
class Randomization:
    """Per-seed randomisation (all draws from the trial's numpy Generator)."""

    ridge_strength: float = 0.20  # +- relative, uniform, on ridge yield and damping [design]
    lateral_offset: float = 0.010  # m, std of the initial lateral position [est]
    heading: float = 0.02  # rad, std of the initial heading [est]
    wheel_phase: bool = True  # random common initial wheel angle in [0, 2 pi / 8) [design]
    # std of the left-right lobe phase offset, rad: both wheels are assembled with aligned
    # lobes; a half-lobe offset would cancel the pitching fundamental the paper sees [est]
    wheel_phase_offset: float = 0.02
    enabled: bool = True
    # m, (low, high): draw the run-up per trial uniformly in this range from a stream of its
    # own (:mod:`paddysim.physics.runup`); None keeps ``RidgeParams.run_up`` (the paper's layout).
    # The sweeps, the CLI and the env draw it by default (``RUN_UP_RANGE_M``) [design,
    # docs/sweeps.md "Run-up"]
    run_up_range: tuple[float, float] | None = None
    # draw the model errors of ``perturbation`` per trial (paddysim.physics.perturbation)
    # [design, docs/sweeps.md "Perturbed physics"]
    perturb: bool = False
    perturbation: PerturbationRanges = field(default_factory=lambda: PerturbationRanges())

    def __post_init__(self) -> None:
        if self.run_up_range is not None:
            check_run_up_range(self.run_up_range)


@dataclass(frozen=True, kw_only=True)
class PerturbationRanges:
    """Model errors beyond the per-seed randomisation: real paddies are not this tank.

    Drawn once per trial when ``Randomization.perturb`` is set, uniformly within each range
    (the IMU noise factor log-uniformly), from a stream of its own (see
    :mod:`paddysim.physics.perturbation`); rationale of each range in docs/sweeps.md
    "Perturbed physics" (the fields tagged [design] there: the project's choice of how far
    a real paddy may differ from the tank).
    """

    # +- relative, on both ridge yields (strength; on top of the +-20 % per-seed draw):
    # hand-packed ridges and field levees of other soils [design]
    ridge_strength: float = 0.40
    # factor range on the bed's contact time constant (BedParams.solref[0], stiffness):
    # softer or firmer mud than the glass-bead bed [est]
    bed_timeconst: tuple[float, float] = (0.7, 1.5)
    # factor range on the lobe-bed friction (BedParams.friction and
    # RobotParams.wheel_friction together: MuJoCo uses the larger of the two) [est]
    bed_friction: tuple[float, float] = (0.75, 1.25)
    water_depth: tuple[float, float] = (0.040, 0.060)  # m, range [design]
    imu_tilt: float = 0.05235987755982989  # rad (3 deg), +- on mounting roll and pitch [design]
    motor_speed: float = 0.15  # +- relative, motor no-load speed (battery, load) [design]
    # factor range on the IMU white noise (accel, gyro, fused roll/pitch) [design]
    imu_noise: tuple[float, float] = (0.5, 2.0)
    # factor range on the gearbox's static friction (MotorParams.gear_friction): its
    # lubricant's temperature, wear and the spread between units of small gear motors [est]
    gear_friction: tuple[float, float] = (0.5, 1.5)
    # +- fraction of the stall current: the current sensor's offset, per wheel (shunt
    # amplifier offset and its drift) [est]
    current_offset: float = 0.02
    # +- relative: the current sensor's gain error, per wheel (shunt tolerance, amplifier
    # gain and the motors' torque-constant spread) [est]
    current_gain: float = 0.10


@dataclass(frozen=True, kw_only=True)
class SceneParams:
    """Everything that defines the physical scene."""

    robot: RobotParams = field(default_factory=RobotParams)
    water: WaterParams = field(default_factory=WaterParams)
    bed: BedParams = field(default_factory=BedParams)
    ridge: RidgeParams = field(default_factory=RidgeParams)
    tank: TankParams = field(default_factory=TankParams)
    sim: SimParams = field(default_factory=SimParams)

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict (for metadata records)."""
        return asdict(self)

    def with_overrides(self, overrides: dict[str, Any]) -> SceneParams:
        """These parameters with ``overrides`` (nested like :meth:`to_dict`, e.g.
        ``{"ridge": {"yield_vertical": 0.0008}}``) replaced; an unknown name raises
        ``ValueError`` naming it.  For calibration probes and experiments."""
        return _overridden(self, overrides, "scene")


def _overridden(obj: Any, values: dict[str, Any], where: str) -> Any:
    """``obj`` (a parameter dataclass) with ``values`` replaced, recursing into nested
    dataclasses for dict values."""
    known = {f.name for f in fields(obj)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(
            f"{where}: no parameter {unknown[0]!r} (known: {', '.join(sorted(known))})"
        )
    changes = {
        k: _overridden(getattr(obj, k), v, f"{where}.{k}")
        if isinstance(v, dict) and is_dataclass(getattr(obj, k))
        else (tuple(v) if isinstance(v, list) else v)
        for k, v in values.items()
    }
    return replace(obj, **changes)
