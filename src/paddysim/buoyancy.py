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
    half = np.asarray(half_size, dtype=np.float64)
    length = 2.0 * half  # edge lengths L_i
    rz = rot9[:, 6:9]  # world z-component of each box axis
    sign = np.copysign(1.0, rz)
    a = np.maximum(np.abs(rz), A_MIN)  # edge rises (clamped about the centre)
    ah = a * half
    # Depth of the surface above the lowest corner, with the (clamped) slopes so the plane
    # pivots about the box centre: z_corner = z_c - sum a_i h_i.
    d = (water_z - center[:, 2]) + ah.sum(axis=1)
    p = d[:, None] - (2.0 * ah) @ _SUBSETS.T  # (n, 8): d - sum_{i in S} a_i L_i
    np.maximum(p, 0.0, out=p)
    p3 = p * p * p
    inv6a = 1.0 / (6.0 * a[:, 0] * a[:, 1] * a[:, 2])
    volume = (p3 @ _SIGNS) * inv6a
    g = ((p3 * p) @ _SIGNS) * (0.25 * inv6a)  # G = sum (-1)^|S| phi^4 / (24 prod a)
    s3k = (p3 * _SIGNS) @ _SUBSETS  # (n, 3) sums over the subsets containing k
    moment = g[:, None] / a + length * s3k * inv6a[:, None]  # M_k = G/a_k + L_k/(6 prod a) sum
    box_volume = length[:, 0] * length[:, 1] * length[:, 2]
    full = volume >= box_volume * (1.0 - 1e-12)
    wet = volume > 0.0
    volume = np.clip(volume, 0.0, box_volume)
    safe = np.where(wet, volume, 1.0)
    u_mean = moment / safe[:, None]
    # The lowest corner lies at -sign_i h_i and u_i grows along sign_i * axis_i; boxes fully
    # under water (or dry) have their centroid at the centre.
    offset = (u_mean - half) * sign
    offset[~wet | full] = 0.0
    r = rot9.reshape(-1, 3, 3)
    centroid = center + (r @ offset[:, :, None])[:, :, 0]
    return SubmergedBoxes(volume=volume, centroid=centroid, fraction=volume / box_volume)


def buoyancy_forces(volume: FloatArray, rho: float, g: float) -> FloatArray:
    """Archimedes' force on each box, N, world frame (+Z up), shape (n, 3).

    Args:
        volume: submerged volumes, m^3, shape (n,).
        rho: water density, kg/m^3.
        g: gravitational acceleration magnitude, m/s^2.
    """
    force = np.zeros((np.shape(volume)[0], 3))
    force[:, 2] = rho * g * np.asarray(volume)
    return force
