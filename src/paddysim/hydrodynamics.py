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

from paddysim.buoyancy import BoxSet
from paddysim.params import WaterParams

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class HydroForces:
    """Net hydrodynamic forces on the robot at one update, world frame, N."""

    buoyancy: FloatArray  # (3,)
    drag: FloatArray  # (3,)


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
        self._boxes = BoxSet(self.half)
        # -A_k / V_box: the drag area of each face scaled by the submerged fraction
        self._neg_face_area_per_volume = -self.face_area / self._boxes.volume[:, None]
        self._rho_g = water.density * gravity
        self._half_rho_cd = 0.5 * water.density * water.drag_coefficient

    def compute(self, data: mujoco.MjData) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Per-body wrenches (n_bodies, 6) [force, torque] and net buoyancy and drag (3,), N."""
        rot9 = data.geom_xmat[self.geoms]
        volume, centroid = self._boxes.volume_and_centroid(
            data.geom_xpos[self.geoms], rot9, self.water.depth
        )
        rot = rot9.reshape(-1, 3, 3)
        buoy_z = self._rho_g * volume  # Archimedes, per box
        # Velocity of each centre of buoyancy: cvel is [rot, lin] about the root subtree com.
        cvel = data.cvel[self.bodies_of_geom]
        v = cvel[:, 3:] + _cross(cvel[:, :3], centroid - data.subtree_com[self.root])
        v_local = np.einsum("nji,nj->ni", rot, v)  # R^T v, box frame
        # F_k = -(c_lin + 1/2 rho C_d |v_k|) A_k v_k, A_k scaled by the submerged fraction
        f_local = np.abs(v_local)
        f_local *= self._half_rho_cd
        f_local += self.water.linear_drag
        f_local *= v_local
        f_local *= self._neg_face_area_per_volume * volume[:, None]
        force = np.einsum("nij,nj->ni", rot, f_local)  # drag, world
        drag = force.sum(axis=0)
        force[:, 2] += buoy_z
        torque = _cross(centroid - data.xipos[self.bodies_of_geom], force)
        wrench = self._agg @ np.concatenate([force, torque], axis=1)
        return wrench, np.array([0.0, 0.0, buoy_z.sum()]), drag

    def apply(self, data: mujoco.MjData) -> HydroForces:
        """Write the wrenches into ``data.xfrc_applied`` and return the net forces."""
        wrench, buoy, drag = self.compute(data)
        data.xfrc_applied[self.bodies] = wrench
        return HydroForces(buoyancy=buoy, drag=drag)


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise cross product of (n, 3) arrays (np.cross is slow for small arrays)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out
