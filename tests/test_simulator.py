"""The simulator core: equilibrium, driving, the soft ridge, the IMU stream, determinism."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from paddysim.errors import SimulationDiverged
from paddysim.physics.params import TRIAL_DURATION_S, Randomization, RidgeParams, SceneParams
from paddysim.physics.simulator import Simulator
from paddysim.physics.trial_config import TrialConfig
from paddysim.trial.run import run_trial

pytestmark = pytest.mark.sim  # every test here steps MuJoCo or uses a fixture that does

G = 9.81  # m/s^2, the scene's gravity (models/scene.xml)


def _dominant_frequency(x: np.ndarray, dt: float) -> float:
    """Frequency (Hz) of the largest periodogram peak of x (mean removed, zero-padded)."""
    n = 4096
    spec = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(x.size), n))
    return float(np.fft.rfftfreq(n, dt)[np.argmax(spec)])


@pytest.fixture(scope="module")
def flat_trial():
    """One full-schedule trial (24 s) without an obstacle (shared by the driving tests)."""
    return run_trial(TrialConfig(height_m=0.0), seed=3)


@pytest.fixture(scope="module")
def ridge_trials():
    """Soft and rigid 50 mm ridges and a soft 30 mm ridge, same seed, 9 s each."""
    out = {}
    for name, h, rigid in (
        ("soft30", 0.03, False),
        ("soft50", 0.05, False),
        ("rigid50", 0.05, True),
    ):
        scene = SceneParams(ridge=RidgeParams(rigid=rigid))
        cfg = TrialConfig(height_m=h, duration_s=9.0, motor_off_s=9.0, scene=scene)
        out[name] = run_trial(cfg, seed=5)
    return out


def test_static_equilibrium_supports_the_weight() -> None:
    """Motors off in 50 mm water: bed + buoyancy = weight (1 %), 20 mm clearance (5 mm)."""
    sim = Simulator(SceneParams(), randomization=Randomization(enabled=False))
    sim.reset(0)
    for _ in range(80):  # 4 s
        sim.step(0.0, 0.0)
    gt = sim.ground_truth()
    late = gt.t > 3.0
    weight = sim.params.robot.mass * G
    support = gt.buoyancy[late, 2].mean() + gt.wheel_load[late].sum(axis=1).mean()
    assert support == pytest.approx(weight, rel=0.01)
    assert gt.buoyancy[late, 2].mean() > 0.1 * weight  # the floats really carry part of it
    m, d = sim.model, sim.data
    for name in ("buoyancy_front", "buoyancy_rear"):
        g = m.geom(name).id
        bottom = d.geom_xpos[g][2] - m.geom_size[g][2]
        assert bottom == pytest.approx(0.020, abs=0.005), name


def test_driving_speed_and_pitching_frequency(flat_trial) -> None:
    """No obstacle: 80-120 mm/s while driving; X' accel and pitch rate peak at 1.0-1.5 Hz."""
    gt, imu = flat_trial.ground_truth, flat_trial.imu
    on = (gt.t > 4.0) & (gt.t < 14.0)
    speed = (gt.pos[on, 0][-1] - gt.pos[on, 0][0]) / (gt.t[on][-1] - gt.t[on][0])
    assert 0.080 <= speed <= 0.120
    sel = (imu.t > 4.0) & (imu.t < 14.0)
    assert 1.0 <= _dominant_frequency(imu.accel[sel, 0], imu.dt) <= 1.5
    assert 1.0 <= _dominant_frequency(imu.gyro[sel, 1], imu.dt) <= 1.5
    assert flat_trial.summary.t_contact_s is None


def test_imu_stream_timing_and_rest_reading(flat_trial) -> None:
    imu = flat_trial.imu
    # Sample k is stamped k x 0.05 s (integer sample clock; the MCAP stamps are integer ns).
    np.testing.assert_array_equal(imu.t, np.arange(imu.n) * 0.05)
    np.testing.assert_allclose(np.diff(imu.t), 0.05, rtol=0, atol=1e-12)
    assert imu.accel.shape == (round(TRIAL_DURATION_S / 0.05), 3)
    # Resting on a random wheel phase the robot may tilt, but |f| = g still holds.
    rest = (imu.t > 1.0) & (imu.t < 2.0)
    assert np.linalg.norm(imu.accel[rest].mean(axis=0)) == pytest.approx(9.81, abs=0.05)


def test_level_robot_at_rest_reads_plus_g_on_z() -> None:
    """REP-145: a level sensor at rest reads +9.81 m/s^2 on Z' (motors off, lobe down)."""
    sim = Simulator(SceneParams(), randomization=Randomization(enabled=False))
    sim.reset(0)
    for _ in range(60):
        sim.step(0.0, 0.0)
    imu = sim.imu_trace()
    rest = imu.t > 1.0
    assert imu.accel[rest, 2].mean() == pytest.approx(9.81, abs=0.05)
    assert np.abs(imu.accel[rest, :2].mean(axis=0)).max() < 0.05
    assert np.abs(imu.gyro[rest].mean(axis=0)).max() < np.radians(0.5)


def test_soft_ridge_contact_and_permanent_deformation(ridge_trials) -> None:
    for name in ("soft30", "soft50"):
        s = ridge_trials[name].summary
        assert s.t_contact_s is not None and 2.0 < s.t_contact_s < 9.0, name
        assert s.ridge_deformation_mm > 0.5, name
        assert s.ridge_volume_displaced_cm3 > 0.0, name
    assert ridge_trials["rigid50"].summary.ridge_deformation_mm == 0.0


def test_soft_ridge_absorbs_impact(ridge_trials) -> None:
    """The peak robot-ridge force is lower against the soft ridge than the rigid one."""
    soft = ridge_trials["soft50"].summary.peak_ridge_force_n
    rigid = ridge_trials["rigid50"].summary.peak_ridge_force_n
    assert soft < rigid
    # Same speed at contact: both approach over the same run-up with the same seed.
    assert ridge_trials["soft50"].summary.t_contact_s == pytest.approx(
        ridge_trials["rigid50"].summary.t_contact_s, abs=0.05
    )


def test_each_step_advances_exactly_one_sample_period() -> None:
    sim = Simulator(SceneParams())
    sim.reset(0)
    for k in range(1, 6):
        sim.step(1.0, 1.0)
        assert sim.data.time == pytest.approx(0.05 * k, abs=1e-12)


def test_no_contact_without_ridge() -> None:
    cfg = TrialConfig(height_m=0.0, duration_s=8.0, motor_off_s=8.0)
    res = run_trial(cfg, seed=1)
    assert res.summary.t_contact_s is None
    assert np.all(res.ground_truth.ridge_normal == 0.0)


def test_same_seed_same_trace_different_seed_differs() -> None:
    cfg = TrialConfig(height_m=0.04, duration_s=3.0, motor_on_s=0.5, motor_off_s=3.0)
    a, b, c = run_trial(cfg, 11), run_trial(cfg, 11), run_trial(cfg, 12)
    for field in ("accel", "gyro", "angles"):
        np.testing.assert_array_equal(getattr(a.imu, field), getattr(b.imu, field))
    assert not np.array_equal(a.imu.accel, c.imu.accel)
    np.testing.assert_array_equal(a.ground_truth.pos, b.ground_truth.pos)


@pytest.mark.parametrize(
    "ridge",
    [
        RidgeParams(),
        RidgeParams(height=0.05),
        RidgeParams(height=0.05, rigid=True),
        RidgeParams(height=0.05, orientation="along"),
    ],
    ids=["flat", "soft", "rigid", "along"],
)
def test_smoke_random_controls_raise_no_warning(ridge, rng) -> None:
    """Every scene steps under random wheel commands without MuJoCo warnings."""
    sim = Simulator(SceneParams(ridge=ridge))
    sim.reset(int(rng.integers(1 << 31)))
    for _ in range(60):
        u = rng.uniform(-1.0, 1.0, size=2)
        sim.step(float(u[0]), float(u[1]))
    assert all(w.number == 0 for w in sim.data.warning)


def test_diverging_simulation_is_reported() -> None:
    """A corrupted state raises SimulationDiverged (the runner turns it into a failed trial)."""
    sim = Simulator(SceneParams())
    sim.reset(0)
    sim.data.qvel[0] = np.nan
    with pytest.raises(SimulationDiverged, match="diverged"):
        sim.step(1.0, 1.0)


def test_simulate_to_file_reports_divergence(tmp_path, monkeypatch) -> None:
    from paddysim.trial import run as runner

    def boom(config, seed):
        raise SimulationDiverged("simulation diverged at t = 1.000 s: mjWARN_BADQACC x1")

    monkeypatch.setattr(runner, "run_trial", boom)
    out = tmp_path / "x.mcap"
    s = runner.simulate_to_file(TrialConfig(), 0, out)
    assert s.status == "failed" and "diverged" in s.error
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_step_rejects_non_finite_commands() -> None:
    sim = Simulator(SceneParams())
    sim.reset(0)
    with pytest.raises(ValueError, match="finite"):
        sim.step(float("nan"), 0.0)


def test_trial_config_validates_height() -> None:
    with pytest.raises(ValueError, match=r"0\.\.100 mm"):
        TrialConfig(height_m=-0.01)
    with pytest.raises(ValueError, match="orientation"):
        replace(TrialConfig(), orientation="diagonal")


def test_robot_half_length_is_the_models() -> None:
    """ROBOT_FRONT/REAR_OFFSET (ridge layout, stranding rule) match the MJCF's collision geoms."""
    import mujoco

    from paddysim.physics.scene import ROBOT_FRONT_OFFSET, ROBOT_REAR_OFFSET

    sim = Simulator(SceneParams(), randomization=Randomization(enabled=False))
    m, d = sim.model, sim.data
    mujoco.mj_kinematics(m, d)
    base = m.body("base_link").id
    xs = []
    for g in range(m.ngeom):
        if m.geom_bodyid[g] == base and m.geom_contype[g]:
            rot = d.geom_xmat[g].reshape(3, 3)  # world <- geom
            if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:  # the bows: their vertices
                k = m.geom_dataid[g]
                verts = m.mesh_vert[m.mesh_vertadr[k] : m.mesh_vertadr[k] + m.mesh_vertnum[k]]
                xs.extend(d.geom_xpos[g, 0] + verts @ rot[0])
            else:  # primitives: the bounding box in the geom frame
                centre = d.geom_xpos[g, 0] + rot[0] @ m.geom_aabb[g, :3]
                half = np.abs(rot[0]) @ m.geom_aabb[g, 3:]
                xs.extend([centre - half, centre + half])
    x0 = d.xpos[base, 0]
    assert max(xs) - x0 == pytest.approx(ROBOT_FRONT_OFFSET, abs=1e-6)
    assert x0 - min(xs) == pytest.approx(ROBOT_REAR_OFFSET, abs=1e-6)


def test_ridge_cell_springs_are_stable_at_the_default_step() -> None:
    """A ridge cell is an explicit spring with implicit damping (``implicitfast``): stable
    for any cell mass while dt k / c < 2, also with the per-seed damping draw at its lowest
    (docs/model.md "Numerics"; 1500 N/m at the 8.33 ms step gave 2.08 and chattering)."""
    scene, r = SceneParams(), Randomization()
    dt = scene.sim.timestep
    ridge = scene.ridge
    for k, c in (
        (ridge.stiffness_vertical, ridge.damping_vertical),
        (ridge.stiffness_horizontal, ridge.damping_horizontal),
    ):
        assert dt * k / (c * (1.0 - r.ridge_strength)) < 2.0, (k, c, dt)
