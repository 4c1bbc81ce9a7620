"""The floats' collision geometry built from boxes (MuJoCo's analytic box pairs).

MuJoCo collides a mesh or a cylinder with a box through its general convex collider
(``ccd``), which costs more than the analytic box-box test and whose contact points move
with sub-millimetre changes of the outline.  :func:`add_float_primitives` replaces the
floats' round ends by polygons of facet boxes (the flat core box stays), and turns the bow
mesh and stern cylinder of ``models/robot.xml`` into display geoms that keep their mass
(so the robot's mass and inertia are unchanged).

Geometry (base_link frame, x forward, z up; :class:`~paddysim.physics.params.FloatShape`):
the bow is the quarter round of radius ``bow_radius`` centred ``bow_radius`` above the
float bottom at the core's x, from the bottom (angle 0) to the nose (90 deg), topped by a
block up to the float top; the stern is the half round of radius ``stern_radius`` centred
at mid-height, from the top over the back to the bottom.  Facet k spans the polygon edge
between angles ``k step`` and ``(k + 1) step``; interior vertices lie on the circle of
radius ``2 r / (1 + cos(step / 2))`` (so the outline errs by equal amounts in and out),
the two end vertices on the round itself.  Units: m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from paddysim.physics.params import FloatShape

FloatArray = NDArray[np.float64]

#: The display geoms the facets replace for collision (their mass stays on them).
ROUND_END_GEOMS = (
    "float_front_bow",
    "float_front_stern",
    "float_rear_bow",
    "float_rear_stern",
)
#: The floats' flat core boxes (``FloatShape.core_collides``).
CORE_GEOMS = ("float_front_core", "float_rear_core")


@dataclass(frozen=True, kw_only=True)
class Facet:
    """One facet box in the x-z plane of base_link: centre (m), pitch angle about +y
    (rad, MuJoCo's positive rotation: x towards -z), half sizes along its own x (the
    polygon edge) and z (the inward depth), m."""

    name: str
    x: float
    z: float
    angle_y: float
    half_length: float
    half_depth: float


def round_vertices(
    centre: tuple[float, float], radius: float, start: float, stop: float, n: int
) -> FloatArray:
    """The polygon of ``n`` edges approximating the arc of ``radius`` about ``centre``
    (x, z) from angle ``start`` to ``stop`` (rad, measured from -z towards +x for a bow,
    i.e. the point ``centre + r (sin a, -cos a)``): (n + 1, 2) vertices, the ends on the
    arc, the interior ones on the circle of radius ``2 r / (1 + cos(step / 2))``."""
    step = (stop - start) / n
    outer = 2.0 * radius / (1.0 + math.cos(step / 2.0))
    angles = start + step * np.arange(n + 1)
    radii = np.full(n + 1, outer)
    radii[0] = radii[-1] = radius
    return np.column_stack([centre[0] + radii * np.sin(angles), centre[1] - radii * np.cos(angles)])


def _facets_along(
    vertices: FloatArray, centre: tuple[float, float], depth: float, prefix: str
) -> list[Facet]:
    facets = []
    for k in range(len(vertices) - 1):
        a, b = vertices[k], vertices[k + 1]
        edge = b - a
        length = float(np.hypot(*edge))
        mid = 0.5 * (a + b)
        normal = np.array([edge[1], -edge[0]]) / length  # right of the edge
        if np.dot(normal, mid - np.asarray(centre)) < 0.0:
            normal = -normal  # outward: away from the round's centre
        centre_box = mid - 0.5 * depth * normal
        # box x axis along the edge: rotation about +y by angle_y maps (1, 0) in (x, z)
        # to (cos, -sin)
        angle = math.atan2(-edge[1], edge[0])
        facets.append(
            Facet(
                name=f"{prefix}{k:02d}",
                x=float(centre_box[0]),
                z=float(centre_box[1]),
                angle_y=angle,
                half_length=0.5 * length,
                half_depth=0.5 * depth,
            )
        )
    return facets


def float_facets(shape: FloatShape) -> list[Facet]:
    """Every facet box and the bows' top blocks of both floats (base_link frame)."""
    facets: list[Facet] = []
    mid_z = 0.5 * (shape.bottom_z + shape.top_z)
    for float_name, core_x in (("front", shape.front_core_x), ("rear", shape.rear_core_x)):
        bow_centre = (core_x, shape.bottom_z + shape.bow_radius)
        bow = round_vertices(bow_centre, shape.bow_radius, 0.0, math.pi / 2, shape.bow_facets)
        facets += _facets_along(
            bow, bow_centre, shape.facet_depth, f"float_{float_name}_bow_facet_"
        )
        # the block above the quarter round, from the nose's height to the float top
        nose_z = bow_centre[1]
        facets.append(
            Facet(
                name=f"float_{float_name}_bow_facet_top",
                x=core_x + 0.5 * shape.bow_radius,
                z=0.5 * (nose_z + shape.top_z),
                angle_y=0.0,
                half_length=0.5 * shape.bow_radius,
                half_depth=0.5 * (shape.top_z - nose_z),
            )
        )
        stern_centre = (core_x, mid_z)
        # from the top (angle pi: the point centre + r (0, +1)) over the back (3 pi / 2)
        # to the bottom (2 pi)
        stern = round_vertices(
            stern_centre, shape.stern_radius, math.pi, 2 * math.pi, shape.stern_facets
        )
        facets += _facets_along(
            stern, stern_centre, shape.facet_depth, f"float_{float_name}_stern_facet_"
        )
    return facets


def add_float_primitives(spec: mujoco.MjSpec, shape: FloatShape) -> int:
    """Make the floats' round ends collide as boxes: add the facet boxes to ``base_link``
    (class ``float``: priority, friction set with the other robot geoms; no mass) and
    stop the bow meshes and stern cylinders from colliding (they keep their mass and stay
    visible).  Returns the number of boxes added."""
    template = spec.geom("float_front_core")  # the facets collide as the floats do
    contype, conaffinity = template.contype, template.conaffinity
    display = ROUND_END_GEOMS if shape.core_collides else (*ROUND_END_GEOMS, *CORE_GEOMS)
    for name in display:
        geom = spec.geom(name)
        geom.contype = 0
        geom.conaffinity = 0
    base = spec.body("base_link")
    facets = float_facets(shape)
    for f in facets:
        g = base.add_geom()
        g.name = f.name
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = [f.half_length, shape.half_width, f.half_depth]
        g.pos = [f.x, 0.0, f.z]
        g.quat = [math.cos(f.angle_y / 2), 0.0, math.sin(f.angle_y / 2), 0.0]
        g.mass = 0.0
        g.density = 0.0
        g.contype = contype
        g.conaffinity = conaffinity
        g.condim = template.condim
        g.priority = template.priority
        g.group = template.group
        g.rgba = template.rgba
    return len(facets)
