"""Build the MuJoCo model of a trial scene (tank, robot, ridge) from :class:`SceneParams`.

``models/scene.xml`` (which includes ``models/robot.xml``) gives the topology and nominal
geometry; the values that SceneParams owns are written into the spec here, and the ridge
is added procedurally (:mod:`paddysim.physics.ridge`), so a scene is configured by dataclasses,
never by editing XML.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from paddysim.physics.float_geometry import add_float_primitives
from paddysim.physics.params import RobotParams, SceneParams
from paddysim.physics.ridge import RidgeLayout, add_ridge, ridge_layout

MODELS_DIR = Path(__file__).resolve().parent / "models"
SCENE_XML = MODELS_DIR / "scene.xml"

#: Robot geoms that displace water (boxes exactly; capsules/cylinders as equal-volume boxes).
#: The floats' massless, non-colliding displacement boxes ``buoyancy_*`` stand in for their
#: round-ended collision geoms ``float_*_core/bow/stern``.
DISPLACING_GEOMS = ("buoyancy_front", "buoyancy_rear", "motor_box", "hull", "deck")
DISPLACING_PREFIXES = ("wheel_left_hub", "wheel_right_hub", "wheel_left_lobe_", "wheel_right_lobe_")
#: Geoms that count for displacement when WaterParams.floats_only is set.
FLOAT_GEOMS = ("buoyancy_front", "buoyancy_rear")
#: Half length of the robot along X, m: its collision geoms span x = -0.1825..0.1825 about
#: base_link (models/robot.xml; checked by tests/test_simulator.py).
ROBOT_HALF_LENGTH = 0.1825
#: base_link origin to the front float's nose and to the rear float's stern, m.
ROBOT_FRONT_OFFSET = ROBOT_HALF_LENGTH
ROBOT_REAR_OFFSET = ROBOT_HALF_LENGTH


@dataclass(frozen=True)
class Scene:
    """A compiled scene and the indices paddysim needs at run time."""

    model: mujoco.MjModel
    params: SceneParams
    ridge: RidgeLayout
    n_cells: int
    wheel_joints: NDArray[np.int_]  # hinge joint ids, left then right
    wheel_actuators: NDArray[np.int_]
    displacing_geoms: NDArray[np.int_]  # geom ids used for buoyancy and drag
    displacing_half_size: NDArray[np.float64]  # (n, 3) equivalent box half sizes, m


def _equivalent_box(model: mujoco.MjModel, g: int) -> np.ndarray:
    """Half sizes of a box with the geom's volume and extent along its local axes, m."""
    size = model.geom_size[g]
    kind = int(model.geom_type[g])
    if kind == int(mujoco.mjtGeom.mjGEOM_BOX):
        return size.copy()
    if kind in (int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_CYLINDER)):
        r, half_len = size[0], size[1]
        if kind == int(mujoco.mjtGeom.mjGEOM_CAPSULE):
            half_len = half_len + 2.0 * r / 3.0  # same volume: pi r^2 (2L + 4r/3)
        side = 0.5 * r * np.sqrt(np.pi)  # square of the same cross-section area
        return np.array([side, side, half_len])
    raise ValueError(f"geom {model.geom(g).name!r}: unsupported type for displacement")


def build_scene(params: SceneParams) -> Scene:
    """Compile the scene for ``params`` (robot at its nominal start pose)."""
    spec = mujoco.MjSpec.from_file(str(SCENE_XML))
    spec.option.timestep = params.sim.timestep
    _configure_tank(spec, params)
    if params.robot.floats.collision == "primitives":
        add_float_primitives(spec, params.robot.floats)
    _configure_robot(spec, params.robot)
    layout = ridge_layout(params.ridge, params.robot.start_x + ROBOT_FRONT_OFFSET)
    n_cells = add_ridge(spec, params.ridge, layout)
    model = spec.compile()
    disp_ids = _displacing_geoms(model, floats_only=params.water.floats_only)
    return Scene(
        model=model,
        params=params,
        ridge=layout,
        n_cells=n_cells,
        wheel_joints=np.array(
            [model.joint("wheel_left_joint").id, model.joint("wheel_right_joint").id]
        ),
        wheel_actuators=np.array(
            [model.actuator("wheel_left_motor").id, model.actuator("wheel_right_motor").id]
        ),
        displacing_geoms=disp_ids,
        displacing_half_size=np.array([_equivalent_box(model, g) for g in disp_ids]),
    )


def _configure_tank(spec: mujoco.MjSpec, params: SceneParams) -> None:
    """Bed (size, contact softness, friction), water surface and walls from ``params``."""
    tank = params.tank
    bed = spec.geom("bed")
    bed.pos = [tank.length / 2, 0.0, 0.0]
    bed.size = [tank.length / 2, tank.width / 2, 0.01]
    bed.solref = list(params.bed.solref)
    bed.solimp = [*params.bed.solimp, 0.5, 2.0]
    bed.friction = [params.bed.friction, 0.005, 0.0001]
    water = spec.geom("water_surface")
    water.pos = [tank.length / 2, 0.0, params.water.depth]
    water.size = [tank.length / 2, tank.width / 2, 0.0001]
    for name, x in (("wall_start", -0.005), ("wall_end", tank.length + 0.005)):
        wall = spec.geom(name)
        wall.pos = [x, 0.0, tank.wall_height / 2]
        wall.size = [0.005, tank.width / 2, tank.wall_height / 2]
    for name, side in (("wall_left", 1.0), ("wall_right", -1.0)):
        wall = spec.geom(name)
        wall.pos = [tank.length / 2, side * (tank.width / 2 + 0.005), tank.wall_height / 2]
        wall.size = [tank.length / 2, 0.005, tank.wall_height / 2]


def _configure_robot(spec: mujoco.MjSpec, robot: RobotParams) -> None:
    """Start x, total mass, friction, IMU mounting and the motors from ``robot``."""
    base = spec.body("base_link")
    base.pos = [robot.start_x, 0.0, base.pos[2]]
    nominal_mass = sum(g.mass for g in spec.geoms if _is_robot_geom(spec, g))
    scale = robot.mass / nominal_mass
    for g in spec.geoms:
        if _is_robot_geom(spec, g):
            g.mass = g.mass * scale
            if g.contype:
                mu = robot.wheel_friction if g.name.startswith("wheel_") else robot.float_friction
                g.friction = [mu, 0.005, 0.0001]
    if any(robot.imu_tilt):  # mounting roll and pitch of the IMU on the deck
        roll, pitch = robot.imu_tilt
        quat = np.zeros(4)
        mujoco.mju_euler2Quat(quat, np.array([roll, pitch, 0.0]), "XYZ")
        spec.site("imu_site").quat = quat
    motor = robot.motor
    kv = motor.stall_torque / motor.no_load_speed
    for side in ("left", "right"):
        act = spec.actuator(f"wheel_{side}_motor")
        act.gainprm[0] = kv
        act.biasprm[2] = -kv
        act.forcerange = [-motor.stall_torque, motor.stall_torque]
        act.ctrlrange = [-motor.no_load_speed, motor.no_load_speed]
        joint = spec.joint(f"wheel_{side}_joint")
        joint.armature = motor.armature
        joint.damping = [motor.gear_damping, 0.0, 0.0]
        joint.frictionloss = motor.gear_friction


def _displacing_geoms(model: mujoco.MjModel, *, floats_only: bool) -> NDArray[np.int_]:
    """Ids of the geoms that displace water (only the floats' boxes with ``floats_only``)."""
    names = [model.geom(g).name for g in range(model.ngeom)]
    if floats_only:
        disp = [g for g, n in enumerate(names) if n in FLOAT_GEOMS]
    else:
        disp = [
            g
            for g, n in enumerate(names)
            if n in DISPLACING_GEOMS or n.startswith(DISPLACING_PREFIXES)
        ]
    return np.array(disp, dtype=int)


def _is_robot_geom(spec: mujoco.MjSpec, geom: mujoco.MjsGeom) -> bool:
    """True for geoms on the robot's bodies (spec level)."""
    body = geom.parent
    while body is not None and body.name not in ("", "world"):
        if body.name == "base_link":
            return True
        body = body.parent
    return False
