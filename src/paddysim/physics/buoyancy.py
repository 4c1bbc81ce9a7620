"""Buoyancy of boxes cut by a flat water plane (closed form, vectorised over boxes).

MuJoCo's fluid model has no free surface, so paddysim computes the submerged part of each
displacing box itself.  For a box with centre ``c``, rotation ``R`` (world <- box, columns
are the box axes) and half sizes ``h``, and the water half-space ``z <= z_w``, the submerged
volume and its centroid follow in closed form from the signed distances of the box's
corners to the plane:

In box coordinates u in [0, L_1] x [0, L_2] x [0, L_3] (from the corner of lowest z),
the submerged set is {u : a . u <= d} with a_i = |R[2, i]| (the rise of the water-plane
normal along each edge) and d the depth of the water surface above that corner.  With
phi(x) = max(x, 0):

    V(d)   = 1 / (6 a1 a2 a3)  * sum_S (-1)^|S| phi(d - sum_{i in S} a_i L_i)^3
    G(d)   = 1 / (24 a1 a2 a3) * sum_S (-1)^|S| phi(d - sum_{i in S} a_i L_i)^4
    M_k    = G / a_k + L_k / (6 a1 a2 a3) * sum_{S containing k} (-1)^|S| phi(...)^3

over the 8 subsets S of {1, 2, 3} (the inclusion-exclusion form of the volume of a
simplex-cut box; M_k = -dG/da_k is the first moment along edge k).  Edges parallel to the
water surface (a_i -> 0) are handled by rotating the plane by at most ``A_MIN`` about the
box centre, which changes the volume only to second order (relative error < 1e-6).

Units: m, m^3, N. Frames: world (Z up); the water plane is horizontal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Smallest edge rise used in the closed form (dimensionless slope), see module docstring.
A_MIN = 1e-4

# The 8 subsets of {0, 1, 2} as a (8, 3) 0/1 matrix and their signs (-1)^|S|.
_SUBSETS = np.array([[(s >> i) & 1 for i in range(3)] for s in range(8)], dtype=np.float64)
_SIGNS = (-1.0) ** _SUBSETS.sum(axis=1)


@dataclass(frozen=True, kw_only=True)
class SubmergedBoxes:
    """Submerged volume and centre of buoyancy of each box.

    Attributes:
        volume: submerged volume, m^3, shape (n,).
        centroid: centre of the submerged volume in world coordinates, m, shape (n, 3)
            (the box centre where nothing is submerged).
        fraction: submerged volume / box volume, shape (n,).
    """

    volume: FloatArray
    centroid: FloatArray
    fraction: FloatArray


class BoxSet:
    """A fixed set of boxes whose submerged part is computed repeatedly (the simulator's).

    Holds what does not change between calls (half sizes, edge lengths, volumes and the
    subset weights of the closed form), so :meth:`submerged` costs about half of
    :func:`submerged_boxes` for the robot's ~20 boxes.

    Args:
        half_size: box half sizes along the box axes, m, shape (n, 3).
    """

    def __init__(self, half_size: FloatArray) -> None:
        self.half = np.array(half_size, dtype=np.float64).reshape(-1, 3)
        self.length = 2.0 * self.half  # edge lengths L_i
        self.volume = self.length[:, 0] * self.length[:, 1] * self.length[:, 2]
        self._full_volume = self.volume * (1.0 - 1e-12)
        # One product for all sums over the subsets: column 0 the signed sum (volume),
        # columns 1-3 the signed sums over the subsets containing k (first moments).
        self._weights = np.column_stack([_SIGNS, _SIGNS[:, None] * _SUBSETS])  # (8, 4)
        # (3, 8): p_S = sum_i a_i h_i (1 - 2 [i in S]) + (z_w - z_c)
        self._corner_rise = 1.0 - 2.0 * _SUBSETS.T
        self._work: dict[str, NDArray[np.generic]] | None = None  # see _buffers

    def submerged(self, center: FloatArray, rot9: FloatArray, water_z: float) -> SubmergedBoxes:
        """Submerged volume and centroid (see :func:`submerged_boxes`).

        Args:
            center: box centres in world coordinates, m, shape (n, 3).
            rot9: rotation matrices world <- box, row-major, shape (n, 9).
            water_z: height of the water surface in world coordinates, m.
        """
        volume, centroid = self.volume_and_centroid(center, rot9, water_z)
        return SubmergedBoxes(volume=volume, centroid=centroid, fraction=volume / self.volume)

    def volume_and_centroid(
        self, center: FloatArray, rot9: FloatArray, water_z: float
    ) -> tuple[FloatArray, FloatArray]:
        """Submerged volume (m^3, (n,)) and its centroid (m, world, (n, 3)), no record built."""
        volume, centroid = self.volume_and_centroid_into(center, rot9, water_z)
        return volume.copy(), centroid.copy()

    def volume_and_centroid_into(
        self, center: FloatArray, rot9: FloatArray, water_z: float
    ) -> tuple[FloatArray, FloatArray]:
        """:meth:`volume_and_centroid` into this set's own buffers (no allocation).

        The returned arrays are overwritten by the next call: the simulator's hot path
        (one call per block), where the per-call numpy overhead on ~20 boxes dominates.
        Every arithmetic operation and its order are those of the allocating form.
        """
        b = self._buffers(center.shape[0])
        half = self.half
        rz = rot9[:, 6:9]  # world z-component of each box axis
        a = np.abs(rz, out=b["a"])
        np.maximum(a, A_MIN, out=a)  # edge rises (clamped about the centre)
        # p_S = d - sum_{i in S} a_i L_i with d = (z_w - z_c) + sum_i a_i h_i, the depth of
        # the surface above the lowest corner (the clamped plane pivots about the centre).
        p = np.matmul(np.multiply(a, half, out=b["t3"]), self._corner_rise, out=b["p"])
        p += np.subtract(water_z, center[:, 2], out=b["t1"])[:, None]
        np.maximum(p, 0.0, out=p)
        p3 = np.multiply(p, p, out=b["p3"])
        p3 *= p
        inv6a = np.multiply(6.0, a[:, 0], out=b["inv6a"])
        inv6a *= a[:, 1]
        inv6a *= a[:, 2]
        np.divide(1.0, inv6a, out=inv6a)
        sums = np.matmul(p3, self._weights, out=b["sums"])  # (n, 4)
        p3 *= p
        g = np.matmul(p3, _SIGNS, out=b["g"])  # G = sum (-1)^|S| phi^4 / (24 prod a)
        g *= np.multiply(0.25, inv6a, out=b["t1"])
        volume = np.multiply(sums[:, 0], inv6a, out=b["volume"])
        # M_k = G / a_k + L_k / (6 prod a) * sum_{S containing k} (-1)^|S| phi^3, and the
        # mean of u_k over the submerged part is M_k / V.
        inside = np.greater(volume, 0.0, out=b["inside"])
        inside &= np.less(volume, self._full_volume, out=b["below"])
        np.minimum(np.maximum(volume, 0.0, out=volume), self.volume, out=volume)
        inv_v = b["inv_v"]  # 1 / V inside, 0 for dry or full boxes (centroid at the centre)
        inv_v.fill(0.0)
        np.divide(1.0, volume, out=inv_v, where=inside)
        m = sums[:, 1:]
        m *= self.length
        m *= inv6a[:, None]
        m += np.divide(g[:, None], a, out=b["t3"])
        # The lowest corner lies at -sign_i h_i and u_i grows along sign_i * axis_i.
        offset = np.multiply(m, inv_v[:, None], out=b["offset"])
        offset -= np.multiply(half, inside[:, None], out=b["t3"])
        offset *= np.copysign(1.0, rz, out=b["t3"])
        centroid = np.add(
            center, np.einsum("nij,nj->ni", rot9.reshape(-1, 3, 3), offset), out=b["centroid"]
        )
        return volume, centroid

    def _buffers(self, n: int) -> dict[str, NDArray[np.generic]]:
        """Work arrays for n boxes (allocated once; n is the set's size)."""
        if self._work is None or self._work["a"].shape[0] != n:
            f = np.float64
            self._work = {
                "a": np.empty((n, 3), f),
                "t3": np.empty((n, 3), f),
                "p": np.empty((n, 8), f),
                "p3": np.empty((n, 8), f),
                "t1": np.empty(n, f),
                "inv6a": np.empty(n, f),
                "sums": np.empty((n, 4), f),
                "g": np.empty(n, f),
                "volume": np.empty(n, f),
                "inside": np.empty(n, bool),
                "below": np.empty(n, bool),
                "inv_v": np.empty(n, f),
                "offset": np.empty((n, 3), f),
                "centroid": np.empty((n, 3), f),
            }
        return self._work


def submerged_boxes(
    center: FloatArray, rot: FloatArray, half_size: FloatArray, water_z: float
) -> SubmergedBoxes:
    """Submerged volume and centroid of boxes below the horizontal plane ``z = water_z``.

    Args:
        center: box centres in world coordinates, m, shape (n, 3).
        rot: rotation matrices world <- box, shape (n, 3, 3) or (n, 9) (row-major, as
            MuJoCo's ``geom_xmat``).
        half_size: box half sizes along the box axes, m, shape (n, 3).
        water_z: height of the water surface in world coordinates, m.
    """
    center = np.asarray(center, dtype=np.float64)
    rot9 = np.asarray(rot, dtype=np.float64).reshape(-1, 9)
    return BoxSet(half_size).submerged(center, rot9, water_z)
