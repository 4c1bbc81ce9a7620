"""The floats' box-built collision geometry keeps the documented outline (within 0.5 mm).

The outline (docs/calibration.md "float bows"; :class:`paddysim.physics.params.FloatShape`):
a pontoon 70 mm tall, bottom 20 mm above the bed; a quarter round of 50 mm at the forward
end, tangent to the bottom; a half round of 35 mm at the aft end.  Checked on the facets'
arithmetic and, by casting rays at the compiled MuJoCo model, on what MuJoCo collides.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from paddysim.physics.float_geometry import ROUND_END_GEOMS, float_facets
from paddysim.physics.params import FloatShape, RidgeParams, RobotParams, SceneParams
from paddysim.physics.scene import build_scene

SHAPE = FloatShape(collision="primitives")
TOLERANCE = 0.5e-3  # m, issue 31


def _box_distance(x: float, z: float, x0: float, x1: float, z0: float, z1: float) -> float:
    """Signed distance (m, + outside) from (x, z) to the rectangle [x0, x1] x [z0, z1]."""
    dx, dz = max(x0 - x, 0.0, x - x1), max(z0 - z, 0.0, z - z1)
    if dx > 0 or dz > 0:
        return math.hypot(dx, dz)
    return -min(x - x0, x1 - x, z - z0, z1 - z)


def _outline_distance(x: float, z: float, core_x: float, s: FloatShape = SHAPE) -> float:
    """Signed distance (m, + outside) from (x, z) to one float's analytic outline: the
    union of the core (15 mm thick, full height), the bow (quarter round below the nose,
    a block above it) and the stern (half round), as models/robot.xml builds it."""
    nose_z = s.bottom_z + s.bow_radius
    core = _box_distance(x, z, core_x - 0.0075, core_x + 0.0075, s.bottom_z, s.top_z)
    block = _box_distance(x, z, core_x, core_x + s.bow_radius, nose_z, s.top_z)
    bow_round = math.hypot(x - core_x, z - nose_z) - s.bow_radius
    bow = max(bow_round, core_x - x, z - nose_z)  # the lower-front quadrant of the disc
    stern_round = math.hypot(x - core_x, z - 0.5 * (s.bottom_z + s.top_z)) - s.stern_radius
    stern = max(stern_round, x - core_x)  # the aft half of the disc
    return min(core, block, bow, stern)


def _box_corners(f) -> np.ndarray:
    c, s = math.cos(f.angle_y), math.sin(f.angle_y)
    ex = np.array([c, -s])  # the box's x axis in (x, z)
    ez = np.array([s, c])
    return np.array(
        [
            [f.x, f.z] + a * f.half_length * ex + b * f.half_depth * ez
            for a in (-1, 1)
            for b in (-1, 1)
        ]
    )


@pytest.mark.parametrize("core_x", [SHAPE.front_core_x, SHAPE.rear_core_x])
def test_facet_boxes_stay_inside_the_outline_and_cover_it(core_x: float) -> None:
    side = "front" if core_x > 0 else "rear"
    facets = [f for f in float_facets(SHAPE) if f.name.startswith(f"float_{side}_")]
    assert len(facets) == SHAPE.bow_facets + 1 + SHAPE.stern_facets
    worst_out = max(_outline_distance(x, z, core_x) for f in facets for x, z in _box_corners(f))
    assert worst_out <= TOLERANCE, worst_out  # nothing sticks out by more than 0.5 mm
    # every point of the round ends lies within 0.5 mm of a facet's outer face
    edges = []
    for f in facets:
        corners = _box_corners(f)
        c, s = math.cos(f.angle_y), math.sin(f.angle_y)
        normal = np.array([s, c])
        # the outer face: the two corners farthest along the outward side
        centre = np.array([f.x, f.z])
        outward = (
            1
            if _outline_distance(*(centre + f.half_depth * normal), core_x)
            > (_outline_distance(*(centre - f.half_depth * normal), core_x))
            else -1
        )
        face = [p for p in corners if np.dot(p - centre, outward * normal) > 0]
        edges.append(face)
    bow_c = np.array([core_x, SHAPE.bottom_z + SHAPE.bow_radius])
    stern_c = np.array([core_x, 0.5 * (SHAPE.bottom_z + SHAPE.top_z)])
    points = [
        bow_c + SHAPE.bow_radius * np.array([math.sin(a), -math.cos(a)])
        for a in np.linspace(0, math.pi / 2, 400)
    ]
    points += [
        stern_c + SHAPE.stern_radius * np.array([math.sin(a), -math.cos(a)])
        for a in np.linspace(math.pi, 2 * math.pi, 400)
    ]
    for p in points:
        d = min(_segment_distance(p, a, b) for a, b in edges)
        assert d <= TOLERANCE, (p, d)


def _segment_distance(p, a, b) -> float:
    ab = b - a
    t = float(np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


@pytest.mark.sim
def test_compiled_floats_collide_as_boxes_with_the_outline() -> None:
    """Rays cast at the compiled model hit float geoms at the outline (within 0.5 mm), and
    every float geom that collides is a box; mass and inertia equal the mesh model's."""
    params = SceneParams(robot=RobotParams(floats=SHAPE), ridge=RidgeParams(height=0.05))
    model = build_scene(params).model
    mesh_model = build_scene(SceneParams(ridge=RidgeParams(height=0.05))).model
    base = model.body("base_link").id
    np.testing.assert_allclose(model.body_inertia[base], mesh_model.body_inertia[base])
    assert model.body_subtreemass[base] == pytest.approx(mesh_model.body_subtreemass[base])
    for name in ROUND_END_GEOMS:
        assert model.geom(name).contype == 0 and model.geom(name).conaffinity == 0
    colliding = [
        g
        for g in range(model.ngeom)
        if model.geom(g).name.startswith("float_") and model.geom_contype[g]
    ]
    assert colliding and all(model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX for g in colliding)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    origin, rot = data.xpos[base].copy(), data.xmat[base].reshape(3, 3).copy()
    group = np.array([0, 0, 0, 1, 0, 0], dtype=np.uint8)  # the floats' group only
    geomid = np.array([-1], dtype=np.int32)
    hits = 0
    for core_x in (SHAPE.front_core_x, SHAPE.rear_core_x):
        for angle in np.linspace(-math.pi, math.pi, 73):
            direction = np.array([math.cos(angle), math.sin(angle)])  # outward, (x, z)
            start_local = np.array([core_x, 0.0, -0.03]) + 0.2 * np.array(
                [direction[0], 0.0, direction[1]]
            )
            start = origin + rot @ start_local
            vec = rot @ np.array([-direction[0], 0.0, -direction[1]])
            dist = mujoco.mj_ray(model, data, start, vec, group, 1, -1, geomid)
            if dist < 0 or not model.geom(geomid[0]).name.startswith("float_"):
                continue
            hit_local = start_local + dist * np.array([-direction[0], 0.0, -direction[1]])
            x, z = hit_local[0], hit_local[2]
            # the other float's outline may be the nearer one for rays that pass it
            d = min(
                abs(_outline_distance(x, z, c)) for c in (SHAPE.front_core_x, SHAPE.rear_core_x)
            )
            assert d <= TOLERANCE, (core_x, angle, x, z, d)
            hits += 1
    assert hits >= 60
