"""Buoyancy and water drag on the robot, applied through ``mjData.xfrc_applied``.

Every displacing robot geom is treated as a box (boxes exactly; capsules and cylinders as
boxes of equal volume and length, see :func:`paddysim.scene._equivalent_box`).  Per box:

* buoyancy rho g V_sub, upward, at the centre of the submerged volume (closed form,
  :mod:`paddysim.buoyancy`);
* drag on the submerged part, per box axis k: F_k = -(c_lin A_k v_k + 1/2 rho C_d A_k |v_k| v_k),
  with A_k the box face normal to axis k scaled by the submerged fraction and v the water-
  relative velocity of the centre of buoyancy (still water).

Forces are summed per body into a wrench about the body's centre of mass (``xipos``), which
is what ``xfrc_applied`` expects.  All arrays are preallocated; one call costs a few tens of
microseconds for the ~20 robot geoms, and the simulator calls it every ``substeps`` steps.
Frames: world.  Units: SI.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from paddysim.buoyancy import submerged_boxes
from paddysim.params import WaterParams

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class HydroForces:
    """Net hydrodynamic forces on the robot at one update, world frame, N."""

    buoyancy: FloatArray  # (3,)
    drag: FloatArray  # (3,)
    submerged_volume: float  # m^3


class Hydrodynamics:
    """Computes and applies buoyancy and drag for a fixed set of displacing geoms."""

    def __init__(
        self,
        model: mujoco.MjModel,
        geoms: NDArray[np.int_],
        half_size: FloatArray,
        water: WaterParams,
        gravity: float,
    ) -> None:
        self.geoms = np.asarray(geoms, dtype=int)
        self.half = np.asarray(half_size, dtype=np.float64)
        self.water = water
        self.g = gravity
        self.bodies_of_geom = model.geom_bodyid[self.geoms].astype(int)
        self.bodies = np.unique(self.bodies_of_geom)
        # Aggregation matrix: (n_bodies, n_geoms) one-hot.
        self._agg = (self.bodies[:, None] == self.bodies_of_geom[None, :]).astype(np.float64)
        # Face areas normal to each box axis: A_x = 4 h_y h_z, ...
        h = self.half
        self.face_area = 4.0 * np.stack(
            [h[:, 1] * h[:, 2], h[:, 0] * h[:, 2], h[:, 0] * h[:, 1]], axis=1
        )
        self.root = int(model.body_rootid[self.bodies[0]])
        self._rho_g = water.density * gravity
        self._half_rho_cd = 0.5 * water.density * water.drag_coefficient

    def compute(self, data: mujoco.MjData) -> tuple[FloatArray, FloatArray, FloatArray, float]:
        """Per-body wrenches (n_bodies, 6) [force, torque], and net buoyancy/drag (3,), volume."""
        pos = data.geom_xpos[self.geoms]
        rot9 = data.geom_xmat[self.geoms]
        sub = submerged_boxes(pos, rot9, self.half, self.water.depth)
        rot = rot9.reshape(-1, 3, 3)
        force = np.zeros((pos.shape[0], 3))
        force[:, 2] = self._rho_g * sub.volume  # Archimedes
        buoy_z = float(force[:, 2].sum())
        # Velocity of each centre of buoyancy: cvel is [rot, lin] about the root subtree com.
        cvel = data.cvel[self.bodies_of_geom]
        v = cvel[:, 3:] + _cross(cvel[:, :3], sub.centroid - data.subtree_com[self.root])
        v_local = (v[:, None, :] @ rot)[:, 0, :]  # R^T v, box frame
        area = self.face_area * sub.fraction[:, None]
        f_local = -area * v_local * (self.water.linear_drag + self._half_rho_cd * np.abs(v_local))
        drag = (rot @ f_local[:, :, None])[:, :, 0]
        force += drag
        torque = _cross(sub.centroid - data.xipos[self.bodies_of_geom], force)
        wrench = self._agg @ np.concatenate([force, torque], axis=1)
        return (
            wrench,
            np.array([0.0, 0.0, buoy_z]),
            drag.sum(axis=0),
            float(sub.volume.sum()),
        )

    def apply(self, data: mujoco.MjData) -> HydroForces:
        """Write the wrenches into ``data.xfrc_applied`` and return the net forces."""
        wrench, buoy, drag, vol = self.compute(data)
        data.xfrc_applied[self.bodies] = wrench
        return HydroForces(buoyancy=buoy, drag=drag, submerged_volume=vol)


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise cross product of (n, 3) arrays (np.cross is slow for small arrays)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out
