"""Archimedes: the closed-form submerged volume and centroid of boxes, and the applied force."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from paddysim.physics.buoyancy import submerged_boxes
from paddysim.physics.hydrodynamics import Hydrodynamics
from paddysim.physics.params import SceneParams, WaterParams
from paddysim.physics.scene import build_scene

HALF = np.array([0.036, 0.12, 0.03])  # a float's displacement box, m


def _monte_carlo(center, rot, half, water_z, rng, n=1_000_000):
    """Independent estimate: uniform points in the box, fraction below the plane."""
    u = rng.uniform(-1.0, 1.0, size=(n, 3)) * half
    p = center + u @ rot.T
    wet = p[:, 2] <= water_z
    return np.prod(2 * half) * wet.mean(), p[wet].mean(axis=0) if wet.any() else center


def test_level_box_matches_prism_volume() -> None:
    # Level box, bottom at z = 0.02, water at 0.05: V = A * 0.03 exactly.
    center = np.array([[0.1, 0.0, 0.05]])
    out = submerged_boxes(center, np.eye(3)[None], HALF[None], water_z=0.05)
    expected = 4 * HALF[0] * HALF[1] * 0.03
    assert out.volume[0] == pytest.approx(expected, rel=1e-6)
    assert out.centroid[0, 2] == pytest.approx(0.035, abs=1e-7)


@pytest.mark.parametrize("seed", range(6))
def test_tilted_boxes_match_monte_carlo(seed: int) -> None:
    rng = np.random.default_rng(seed)
    rot = Rotation.random(random_state=seed).as_matrix()
    center = np.array([0.0, 0.0, rng.uniform(0.0, 0.08)])
    vol, cen = _monte_carlo(center, rot, HALF, 0.05, rng)
    out = submerged_boxes(center[None], rot[None], HALF[None], water_z=0.05)
    box = np.prod(2 * HALF)
    # Monte Carlo std of the volume: box * sqrt(f(1-f)/n) < 0.1 % of the box volume.
    assert out.volume[0] == pytest.approx(vol, abs=0.005 * box)
    if vol > 0.05 * box:
        assert out.volume[0] == pytest.approx(vol, rel=0.01)
        # Monte Carlo std of a centroid coordinate is about 0.03 mm here: 0.25 mm is > 5 sigma.
        np.testing.assert_allclose(out.centroid[0], cen, atol=2.5e-4)


def test_out_of_water_and_fully_submerged() -> None:
    rot = Rotation.from_euler("y", 0.3).as_matrix()[None]
    dry = submerged_boxes(np.array([[0, 0, 0.5]]), rot, HALF[None], water_z=0.05)
    wet = submerged_boxes(np.array([[0, 0, -0.5]]), rot, HALF[None], water_z=0.05)
    assert dry.volume[0] == 0.0
    assert wet.volume[0] == pytest.approx(np.prod(2 * HALF), rel=1e-9)
    np.testing.assert_allclose(wet.centroid[0], [0, 0, -0.5], atol=1e-12)


@pytest.mark.sim
@pytest.mark.parametrize(
    ("z", "pitch"), [(0.085, 0.0), (0.09, 0.08), (0.07, -0.12), (0.30, 0.0), (-0.2, 0.0)]
)
def test_applied_buoyancy_is_rho_g_v(z: float, pitch: float) -> None:
    """The force applied to the robot equals rho g V_sub of its floats at known poses."""
    params = SceneParams(water=WaterParams(floats_only=True))
    scene = build_scene(params)
    m = scene.model
    d = mujoco.MjData(m)
    d.qpos[2] = z
    d.qpos[3:7] = Rotation.from_euler("y", pitch).as_quat(scalar_first=True)
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    hydro = Hydrodynamics(m, scene.displacing_geoms, scene.displacing_half_size, params.water, 9.81)
    forces = hydro.apply(d)
    # Independent volume: each float box by Monte Carlo in its world pose.
    rng = np.random.default_rng(7)
    vol = 0.0
    for g in scene.displacing_geoms:
        rot = d.geom_xmat[g].reshape(3, 3)
        v, _ = _monte_carlo(d.geom_xpos[g], rot, m.geom_size[g], params.water.depth, rng)
        vol += v
    expected = params.water.density * 9.81 * vol
    box = sum(np.prod(2 * m.geom_size[g]) for g in scene.displacing_geoms)
    assert forces.buoyancy[2] == pytest.approx(
        expected, abs=0.01 * params.water.density * 9.81 * box
    )
    if vol > 0.1 * box:
        assert forces.buoyancy[2] == pytest.approx(expected, rel=0.01)
    # And the wrench really lands on the robot: xfrc_applied's force sums to the buoyancy.
    assert d.xfrc_applied[:, 2].sum() == pytest.approx(
        forces.buoyancy[2] + forces.drag[2], rel=1e-12, abs=1e-12
    )
