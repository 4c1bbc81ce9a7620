"""Buoyancy and water drag on the robot, applied through ``mjData.xfrc_applied``.

Every displacing robot geom is treated as a box (boxes exactly; capsules and cylinders as
boxes of equal volume and length, see :func:`paddysim.physics.scene._equivalent_box`).  Per box:

* buoyancy rho g V_sub, upward, at the centre of the submerged volume (closed form,
  :mod:`paddysim.physics.buoyancy`);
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

from paddysim.physics import kernels
from paddysim.physics.buoyancy import _SIGNS, A_MIN, BoxSet
from paddysim.physics.params import WaterParams

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class HydroForces:
    """Net hydrodynamic forces on the robot at one update, world frame, N."""

    buoyancy: FloatArray  # (3,)
    drag: FloatArray  # (3,)


class Hydrodynamics:
    """Computes and applies buoyancy and drag for a fixed set of displacing geoms.

    Args:
        model: the compiled model.
        geoms: ids of the displacing geoms (each treated as a box).
        half_size: their box half sizes, m, (n, 3).
        water: water parameters.
        gravity: magnitude of gravity, m/s^2.
        compiled: use the numba kernels of :mod:`paddysim.physics.kernels` (bit-identical
            results, about a tenth of the cost); None = when available.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        geoms: NDArray[np.int_],
        half_size: FloatArray,
        water: WaterParams,
        gravity: float,
        *,
        compiled: bool | None = None,
    ) -> None:
        fits = len(geoms) <= kernels.MAX_BOXES
        if compiled is None:
            compiled = kernels.AVAILABLE and fits
        elif compiled and not (kernels.AVAILABLE and fits):
            raise ValueError(
                "compiled hydrodynamics need numba (pip install paddysim[fast]), "
                f"{kernels.ENV_SWITCH} != 0 and at most {kernels.MAX_BOXES} boxes"
            )
        self.compiled = compiled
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
        # Preallocated work arrays of the per-block update (n geoms, b bodies).
        n, nb = self.geoms.size, self.bodies.size
        self._rot9 = np.empty((n, 9))
        self._rot = self._rot9.reshape(n, 3, 3)
        self._center = np.empty((n, 3))
        self._buoy_z = np.empty(n)
        # Flat indices into cvel (nbody, 6) [rot, lin] giving rows [wx wy wz wx wy vx vy vz].
        self._cvel_idx = self.bodies_of_geom[:, None] * 6 + np.array([0, 1, 2, 0, 1, 3, 4, 5])
        self._cvel = np.empty((n, 8))
        self._relx = np.empty((n, 5))  # lever arm, rows [x y z x y]
        self._forcex = np.empty((n, 5))
        self._xipos = np.empty((n, 3))
        self._v = np.empty((n, 3))
        self._t3 = np.empty((n, 3))
        self._fw = np.empty((n, 6))  # [force, torque] per geom
        self._wrench = np.empty((nb, 6))
        self._cross_t = np.empty((n, 3))
        self._cross_out = np.empty((n, 3))
        # Rows of xfrc_applied written: a slice when the bodies are consecutive (a view).
        lo, hi = int(self.bodies[0]), int(self.bodies[-1]) + 1
        consecutive = hi - lo == nb
        self._body_rows: slice | NDArray[np.int_] = slice(lo, hi) if consecutive else self.bodies
        # Work arrays of the compiled path (kernels.corner_powers, forces).
        self._a = np.empty((n, 3))
        self._inv6a = np.empty(n)
        self._p3 = np.empty((n, 8))
        self._p4 = np.empty((n, 8))
        self._sums = np.empty((n, 4))
        self._g = np.empty(n)
        self._corner_rise = np.ascontiguousarray(self._boxes._corner_rise)
        self._full_volume = self._boxes._full_volume

    def apply(self, data: mujoco.MjData) -> HydroForces:
        """Write the wrenches into ``data.xfrc_applied`` and return the net forces."""
        net = np.zeros(6)
        self.apply_into(data, net)
        return HydroForces(buoyancy=net[:3], drag=net[3:])

    def apply_into(self, data: mujoco.MjData, net: FloatArray) -> None:
        """:meth:`apply` without allocation: net buoyancy and drag into ``net`` (6,), N.

        ``net[0:3]`` = buoyancy, ``net[3:6]`` = drag (world); the simulator's per-block call.
        """
        data.xfrc_applied[self._body_rows] = self._compute_into(data, net)

    def _compute_into(self, data: mujoco.MjData, net: FloatArray) -> FloatArray:
        """Wrenches (a buffer, overwritten next call) and net buoyancy + drag into ``net``."""
        if self.compiled:
            return self._compute_compiled(data, net)
        return self._compute_numpy(data, net)

    def _compute_compiled(self, data: mujoco.MjData, net: FloatArray) -> FloatArray:
        """:meth:`_compute_numpy` in two compiled loops and the three numpy matrix products
        whose summation order is the BLAS library's (bit-identical results)."""
        kernels.corner_powers(
            data.geom_xmat,
            data.geom_xpos,
            self.geoms,
            self.half,
            self._corner_rise,
            self.water.depth,
            A_MIN,
            self._rot9,
            self._center,
            self._a,
            self._inv6a,
            self._p3,
            self._p4,
        )
        boxes = self._boxes
        sums = np.matmul(self._p3, boxes._weights, out=self._sums)
        g = np.matmul(self._p4, _SIGNS, out=self._g)
        kernels.forces(
            sums,
            g,
            self._a,
            self._inv6a,
            self._rot9,
            self._center,
            self.half,
            boxes.length,
            boxes.volume,
            self._full_volume,
            data.cvel,
            data.subtree_com,
            data.xipos,
            self.bodies_of_geom,
            self.root,
            self._rho_g,
            self._half_rho_cd,
            self.water.linear_drag,
            self._neg_face_area_per_volume,
            self._buoy_z,
            self._fw,
            net,
        )
        return np.matmul(self._agg, self._fw, out=self._wrench)

    def _compute_numpy(self, data: mujoco.MjData, net: FloatArray) -> FloatArray:
        """Wrenches (a buffer, overwritten next call) and net buoyancy + drag into ``net``.

        Same operations in the same order as the original allocating form (bit-identical
        results); only the temporaries are preallocated and the cross products batched.
        """
        rot9 = np.take(data.geom_xmat, self.geoms, axis=0, out=self._rot9)
        center = np.take(data.geom_xpos, self.geoms, axis=0, out=self._center)
        volume, centroid = self._boxes.volume_and_centroid_into(center, rot9, self.water.depth)
        rot = self._rot
        buoy_z = np.multiply(self._rho_g, volume, out=self._buoy_z)  # Archimedes, per box
        # Velocity of each centre of buoyancy: cvel is [rot, lin] about the root subtree com.
        # Rows [w_x w_y w_z w_x w_y v_x v_y v_z]: the angular rate extended for _cross.
        cvel = np.take(data.cvel.ravel(), self._cvel_idx, out=self._cvel)
        rel = self._relx
        np.subtract(centroid, data.subtree_com[self.root], out=rel[:, :3])
        rel[:, 3:] = rel[:, :2]
        v = np.add(cvel[:, 5:], self._cross(cvel, rel), out=self._v)
        v_local = np.einsum("nji,nj->ni", rot, v)  # R^T v, box frame
        # F_k = -(c_lin + 1/2 rho C_d |v_k|) A_k v_k, A_k scaled by the submerged fraction
        f_local = np.abs(v_local)
        f_local *= self._half_rho_cd
        f_local += self.water.linear_drag
        f_local *= v_local
        f_local *= np.multiply(self._neg_face_area_per_volume, volume[:, None], out=self._t3)
        force = np.einsum("nij,nj->ni", rot, f_local)  # drag, world
        force.sum(axis=0, out=net[3:])
        force[:, 2] += buoy_z
        net[:2] = 0.0
        net[2] = buoy_z.sum()
        fw = self._fw
        fw[:, :3] = force
        fx = self._forcex
        fx[:, :3] = force
        fx[:, 3:] = force[:, :2]
        xipos = np.take(data.xipos, self.bodies_of_geom, axis=0, out=self._xipos)
        np.subtract(centroid, xipos, out=rel[:, :3])
        rel[:, 3:] = rel[:, :2]
        fw[:, 3:] = self._cross(rel, fx)  # torque
        return np.matmul(self._agg, fw, out=self._wrench)

    def _cross(self, a: FloatArray, b: FloatArray) -> FloatArray:
        """Row-wise cross product into a buffer; a and b are rows [x y z x y] (n, >= 5).

        Per element exactly ``a_1 b_2 - a_2 b_1`` etc. (np.cross is slow for small arrays);
        the extended rows make the cyclic shifts views, so it is 3 numpy calls.
        """
        t = np.multiply(a[:, 1:4], b[:, 2:5], out=self._cross_t)
        return np.subtract(t, np.multiply(a[:, 2:5], b[:, 1:4], out=self._cross_out), out=t)
