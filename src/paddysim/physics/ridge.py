"""The soft ridge: a procedural grid of elastic-plastic cells (MuJoCo 4 ``springyield``).

Each cell is a box body (the packed glass beads above one footprint of ``cell_size``) on
two slide joints: vertical (compaction: the robot presses the column down) and horizontal
along the direction of travel (bulldozing: the robot pushes the column ahead).  Each joint
carries an elastic-perfectly-plastic spring (stiffness k, elastic range +-yield, so the
yield force is k * yield) plus viscous damping, so the ridge absorbs impact and stays
deformed where it was pushed.  Cells collide with the robot only (no cell-cell or
cell-bed contacts) and their weight is compensated (``gravcomp``): the bead column's
strength carries it.  :class:`RidgeState` hardens the yield force with compaction in the
spirit of Bekker's pressure-sinkage law (sigma = (k_c/b + k_phi) z^n, Chrono SCM) by
scaling the elastic range with the plastic displacement.

Frames: world; the ridge's near face lies ``run_up`` ahead of the robot's front.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from paddysim.physics.params import ORIENTATIONS, RidgeParams

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int_]


@dataclass(frozen=True, kw_only=True)
class RidgeLayout:
    """Where the ridge is: footprint extent in world x and y, m."""

    x_near: float  # m, face met first by the robot
    x_far: float  # m, far face (the robot's rear must pass it to clear)
    y_min: float
    y_max: float
    height: float  # m


def ridge_layout(params: RidgeParams, robot_front_x: float) -> RidgeLayout:
    """Footprint of the ridge given the robot's initial front x (m, world)."""
    if params.orientation == "across":
        size_x, size_y = params.length_along, params.length_across
    elif params.orientation == "along":
        size_x, size_y = params.length_across, params.length_along
    else:
        raise ValueError(
            f"unknown ridge orientation {params.orientation!r} ({'|'.join(ORIENTATIONS)})"
        )
    x_near = robot_front_x + params.run_up
    return RidgeLayout(
        x_near=x_near,
        x_far=x_near + size_x,
        y_min=-size_y / 2,
        y_max=size_y / 2,
        height=params.height,
    )


def _cell_edges(lo: float, hi: float, pitch: float) -> FloatArray:
    n = max(1, round((hi - lo) / pitch))
    return np.linspace(lo, hi, n + 1)


def add_ridge(spec: mujoco.MjSpec, params: RidgeParams, layout: RidgeLayout) -> int:
    """Add the ridge cells to the body ``ridge_link`` of ``spec``; return the cell count.

    Nothing is added for a zero height.  ``params.rigid`` builds the same cells without
    joints (a rigid obstacle of the same shape, for comparison).
    """
    if params.height <= 0.0:
        return 0
    ridge = spec.body("ridge_link")
    ridge.pos = [0.0, 0.0, 0.0]
    cell_class = spec.find_default("ridge_cell")
    xs = _cell_edges(layout.x_near, layout.x_far, params.cell_size)
    ys = _cell_edges(layout.y_min, layout.y_max, params.cell_size)
    h = params.height
    count = 0
    for i in range(len(xs) - 1):
        for j in range(len(ys) - 1):
            cx, cy = 0.5 * (xs[i] + xs[i + 1]), 0.5 * (ys[j] + ys[j + 1])
            hx, hy = 0.5 * (xs[i + 1] - xs[i]), 0.5 * (ys[j + 1] - ys[j])
            body = ridge.add_body(name=f"ridge_cell_{i}_{j}", pos=[cx, cy, h / 2], gravcomp=1.0)
            if not params.rigid:
                body.add_joint(
                    name=f"ridge_cell_{i}_{j}_z",
                    type=mujoco.mjtJoint.mjJNT_SLIDE,
                    axis=[0, 0, 1],
                    stiffness=[params.stiffness_vertical, 0.0, 0.0],
                    springyield=params.yield_vertical,
                    damping=[params.damping_vertical, 0.0, 0.0],
                    range=[-params.max_compaction * h, 0.02],
                    limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                )
                body.add_joint(
                    name=f"ridge_cell_{i}_{j}_x",
                    type=mujoco.mjtJoint.mjJNT_SLIDE,
                    axis=[1, 0, 0],
                    stiffness=[params.stiffness_horizontal, 0.0, 0.0],
                    springyield=params.yield_horizontal,
                    damping=[params.damping_horizontal, 0.0, 0.0],
                )
            body.add_geom(
                default=cell_class,  # models/scene.xml: box, collides with the robot only
                name=f"ridge_cell_{i}_{j}_geom",
                size=[hx, hy, h / 2],
                mass=params.bulk_density * 8.0 * hx * hy * (h / 2),
                friction=[params.friction, 0.005, 0.0001],
            )
            count += 1
    return count


class RidgeState:
    """Runtime view of the ridge's cells in a compiled model: plastic state and hardening.

    Reads ``mjData.plastic`` in bulk; ``update_hardening`` rescales ``jnt_springyield`` so
    the yield force grows with plastic displacement (called at the hydrodynamics rate).
    """

    def __init__(self, model: mujoco.MjModel, params: RidgeParams) -> None:
        self.params = params
        names = [model.joint(j).name for j in range(model.njnt)]
        self.z_joints = np.array(
            [j for j, n in enumerate(names) if n.startswith("ridge_cell_") and n.endswith("_z")],
            dtype=int,
        )
        self.x_joints = np.array(
            [j for j, n in enumerate(names) if n.startswith("ridge_cell_") and n.endswith("_x")],
            dtype=int,
        )
        z, x = self.z_joints, self.x_joints
        self.z_plastic_adr = model.jnt_plasticadr[z].astype(int)
        self.x_plastic_adr = model.jnt_plasticadr[x].astype(int)
        self.z_qpos_spring = model.qpos_spring[model.jnt_qposadr[z]]
        self.x_qpos_spring = model.qpos_spring[model.jnt_qposadr[x]]
        self.z_yield0 = model.jnt_springyield[z].copy()
        self.x_yield0 = model.jnt_springyield[x].copy()
        cell_area = params.cell_size**2
        self.cell_area = cell_area
        # Both joint sets in one array for the per-block hardening update (vertical first).
        self._joints = np.concatenate([self.z_joints, self.x_joints])
        self._plastic_adr = np.concatenate([self.z_plastic_adr, self.x_plastic_adr])
        self._qpos_spring = np.concatenate([self.z_qpos_spring, self.x_qpos_spring])
        self._yield0 = np.concatenate([self.z_yield0, self.x_yield0])
        if self.deformable:
            rate = np.concatenate(
                [
                    np.full(self.z_joints.size, params.hardening / params.height),
                    np.full(self.x_joints.size, params.hardening_horizontal / params.height),
                ]
            )
        else:
            rate = np.zeros(0)
        self._hardening_rate = rate  # 1/m, per joint

    @property
    def deformable(self) -> bool:
        """True when the ridge has joints (a soft ridge with at least one cell)."""
        return self.z_joints.size > 0

    def plastic_displacement(self, data: mujoco.MjData) -> tuple[FloatArray, FloatArray]:
        """Permanent (plastic) displacement of each cell, vertical and horizontal, m."""
        if not self.deformable:
            return np.zeros(0), np.zeros(0)
        dz = data.plastic[self.z_plastic_adr] - self.z_qpos_spring
        dx = data.plastic[self.x_plastic_adr] - self.x_qpos_spring
        return dz, dx

    def update_hardening(self, model: mujoco.MjModel, data: mujoco.MjData, scale: float) -> None:
        """Set each cell's elastic range to yield0 * scale * (1 + c * |plastic| / h).

        c is ``hardening`` for the vertical (compaction) joints and
        ``hardening_horizontal`` for the horizontal (bulldozing) joints.
        """
        if not self.deformable:
            return
        plastic = np.abs(data.plastic[self._plastic_adr] - self._qpos_spring)
        model.jnt_springyield[self._joints] = (
            self._yield0 * scale * (1.0 + self._hardening_rate * plastic)
        )
