"""Pictures and videos of a simulated trial: MuJoCo's offscreen renderer and a side camera.

The camera is a MuJoCo viewer camera (``mjvCamera``) that tracks the robot: every frame
it looks at a point at the water line just ahead of the base link, from the robot's
right-hand side and slightly above the water, so a frame shows the robot, the ridge ahead
of it and the water line (the transparent blue plane at the water depth).  It is an
abstract camera, so the scene's MJCF is not changed.  World +X (the driving direction)
points to the right of the image.

Headless machines need an offscreen OpenGL backend: ``import paddysim`` sets
``MUJOCO_GL=egl`` when no display is set (MuJoCo reads it at its first import).  When no
backend loads, :class:`TrialRenderer` raises :class:`RenderUnavailable` with a one-line
message naming ``MUJOCO_GL``.

Videos need the ``video`` extra (``pip install -e '.[video]'``: imageio with its ffmpeg
plugin) and are written atomically (a temporary file in the same directory, then
renamed).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from numpy.typing import NDArray

from detector.fileio import atomic_path

if TYPE_CHECKING:
    from paddysim.physics.simulator import Simulator
    from paddysim.physics.trial_config import TrialConfig

FrameArray = NDArray[np.uint8]

#: Default rendered frame size, pixels (4:3; about 0.14 s a frame with EGL on llvmpipe).
DEFAULT_WIDTH, DEFAULT_HEIGHT = 480, 360

#: Geom groups drawn: 0 tank and bed, 1 water surface, 2 robot visuals, 3 robot collision
#: shapes (floats, wheel lobes).  Group 4 (the massless displacement boxes) is hidden.
VISIBLE_GEOM_GROUPS = (0, 1, 2, 3)


#: Ambient part of the viewer's headlight (MuJoCo's default 0.1 leaves the side view dark).
HEADLIGHT_AMBIENT = (0.45, 0.45, 0.45)


class RenderUnavailable(RuntimeError):
    """No OpenGL backend could be loaded (see the message: it names MUJOCO_GL)."""


@dataclass(frozen=True, kw_only=True)
class CameraParams:
    """The tracking side camera [task: a choice of the rendering, not of the physics]."""

    distance: float = 1.2  # m from the tracked point: the robot (0.37 m) and the ridge fit
    azimuth: float = 90.0  # degrees: looks along world +Y, so world +X is the image's right
    elevation: float = -20.0  # degrees, < 0 looks down: the water line shows as a band
    lookat_height: float = 0.05  # m, tracked point's height above the bed (the water line)
    lead: float = 0.12  # m ahead of the robot (world +X), so the ridge in front is in view


#: Named camera placements (the env's ``camera`` argument): ``side`` (the default, the
#: ridge and the water line from the tank's side), ``chase`` (from behind and above,
#: looking along the path over the robot to the ridge) and ``top`` (straight down on the
#: robot and the ridge; the path runs left to right).
CAMERAS: dict[str, CameraParams] = {
    "side": CameraParams(),
    "chase": CameraParams(distance=0.9, azimuth=0.0, elevation=-30.0, lead=0.25),
    "top": CameraParams(distance=1.4, azimuth=90.0, elevation=-89.0, lead=0.15),
}


def camera_params(camera: str | CameraParams) -> CameraParams:
    """A camera placement: ``camera`` itself, or the preset of :data:`CAMERAS` it names;
    ValueError naming the presets otherwise."""
    if isinstance(camera, CameraParams):
        return camera
    if camera not in CAMERAS:
        raise ValueError(
            f"camera must be one of {sorted(CAMERAS)} or a CameraParams, got {camera!r}"
        )
    return CAMERAS[camera]


def gl_backend() -> str:
    """The ``MUJOCO_GL`` value MuJoCo was imported with ('' means its default, GLFW)."""
    return os.environ.get("MUJOCO_GL", "")


class TrialRenderer:
    """Offscreen frames of a :class:`~paddysim.physics.simulator.Simulator` from the side camera.

    Args:
        model: the compiled model to draw (``sim.model``).  Its offscreen framebuffer is
            enlarged (a visual-only setting) when ``width`` x ``height`` exceed it.
        width, height: frame size, pixels.
        camera: the camera placement.
        body: name of the body the camera tracks.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        *,
        width: int = DEFAULT_WIDTH,
        height: int = DEFAULT_HEIGHT,
        camera: CameraParams | None = None,
        body: str = "base_link",
    ) -> None:
        if not (isinstance(width, int) and isinstance(height, int) and width > 0 and height > 0):
            raise ValueError(f"width and height must be positive integers, got {width}x{height}")
        self.model = model
        self.width, self.height = width, height
        vis = model.vis.global_
        model.vis.headlight.ambient[:] = HEADLIGHT_AMBIENT  # visual only: brighter shadows
        vis.offwidth = max(int(vis.offwidth), width)
        vis.offheight = max(int(vis.offheight), height)
        try:
            self._renderer = mujoco.Renderer(model, height=height, width=width)
        except Exception as exc:  # ImportError, RuntimeError, mujoco.FatalError: backend-specific
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise RenderUnavailable(
                f"no OpenGL backend for rendering (MUJOCO_GL={gl_backend()!r}; set MUJOCO_GL "
                "to egl, osmesa or glfw before mujoco is imported, or import paddysim before "
                f"mujoco): {msg}"
            ) from None
        p = camera if camera is not None else CameraParams()
        self.camera_params = p
        self._body = model.body(body).id
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.distance, cam.azimuth, cam.elevation = p.distance, p.azimuth, p.elevation
        self.camera = cam
        self._option = mujoco.MjvOption()
        self._option.geomgroup[:] = 0
        for g in VISIBLE_GEOM_GROUPS:
            self._option.geomgroup[g] = 1

    def frame(self, data: mujoco.MjData) -> FrameArray:
        """An RGB frame (height, width, 3) of ``data``'s current state."""
        p = self.camera_params
        x, y, _ = data.xpos[self._body]
        # follow the robot along the tank and across it; hold the height at the water line
        self.camera.lookat[:] = [x + p.lead, y, p.lookat_height]
        self._renderer.update_scene(data, camera=self.camera, scene_option=self._option)
        return self._renderer.render().copy()

    def depth(self, data: mujoco.MjData) -> NDArray[np.float32]:
        """Depth (height, width), float32, m from the camera to the nearest surface drawn at
        each pixel, in :meth:`frame`'s view (MuJoCo's depth rendering: transparent geoms,
        the tank walls and the water surface, are drawn too)."""
        r = self._renderer
        r.enable_depth_rendering()
        try:
            self.frame(data)  # place the camera and the scene as frame() does
            out = r.render().astype(np.float32, copy=True)
        finally:
            r.disable_depth_rendering()
        return out

    def segment(self, data: mujoco.MjData) -> NDArray[np.int32]:
        """Geom id drawn at each pixel (height, width) of :meth:`frame`'s view, -1 where
        no geom is drawn (for tests and masks).  Transparent geoms (tank walls, water
        surface) are left out: segmentation would draw them opaque."""
        alpha = self.model.geom_rgba[:, 3].copy()
        self.model.geom_rgba[alpha < 1.0, 3] = 0.0  # alpha 0: MuJoCo does not draw the geom
        r = self._renderer
        r.enable_segmentation_rendering()
        try:
            self.frame(data)  # place the camera and the scene as frame() does
            seg = r.render()
        finally:
            r.disable_segmentation_rendering()
            self.model.geom_rgba[:, 3] = alpha
        ids = seg[..., 0].astype(np.int32)
        ids[seg[..., 1] != int(mujoco.mjtObj.mjOBJ_GEOM)] = -1
        return ids

    def close(self) -> None:
        """Free the GL context."""
        self._renderer.close()

    def __enter__(self) -> TrialRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


#: What a missing ``video`` extra is told.
VIDEO_EXTRA_MISSING = (
    "writing a video needs imageio with its ffmpeg plugin: pip install 'paddysim[video]'"
)


def require_video_support() -> None:
    """Raise ModuleNotFoundError (one line) unless imageio and its ffmpeg plugin import;
    cheap, so a command can check before it simulates anything."""
    try:
        import imageio.v2  # noqa: F401
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise ModuleNotFoundError(VIDEO_EXTRA_MISSING) from None


def write_video(path: str | Path, frames: Iterable[FrameArray], fps: float) -> int:
    """Write RGB frames to an MP4 (H.264) file atomically; return the number of frames.

    Raises:
        ModuleNotFoundError: imageio (the ``video`` extra) is not installed.
    """
    require_video_support()
    import imageio.v2 as imageio

    path = Path(path)
    n = 0
    # a staging name with the real suffix (ffmpeg picks the container from it), renamed
    # into place through atomic_path
    with atomic_path(path) as tmp, tempfile.TemporaryDirectory(dir=tmp.parent) as stage:
        staged = Path(stage) / (path.stem + (path.suffix or ".mp4"))
        # macro_block_size=1: any frame size, no silent resize to a multiple of 16
        with imageio.get_writer(staged, fps=fps, macro_block_size=1, ffmpeg_log_level="error") as w:
            for f in frames:
                w.append_data(f)
                n += 1
        os.replace(staged, tmp)
    return n


def trial_frames(
    sim: Simulator,
    config: TrialConfig,
    seed: int,
    renderer: TrialRenderer,
    *,
    t_start_s: float = 0.0,
    t_end_s: float | None = None,
) -> Iterable[FrameArray]:
    """Run the trial ``(config, seed)`` on ``sim`` (as :func:`paddysim.trial.run.run_trial`
    does) and yield one frame per IMU sample with t_start_s <= t <= t_end_s (s from the
    trial's start; default to its end)."""
    sim.reset(seed)
    dt = 1.0 / config.imu.rate_hz
    n = round(config.duration_s / dt)
    t_end = config.duration_s if t_end_s is None else t_end_s
    if t_start_s <= 0.0:
        yield renderer.frame(sim.data)
    for k in range(1, n):
        t = k * dt
        if t > t_end + 1e-9:
            break
        u = config.motor_at(t)
        sim.step(u, u)
        if t >= t_start_s - 1e-9:
            yield renderer.frame(sim.data)


def render_trial_video(
    config: TrialConfig,
    seed: int,
    path: str | Path,
    *,
    width: int = DEFAULT_WIDTH,
    height: int = DEFAULT_HEIGHT,
    t_start_s: float = 0.0,
    t_end_s: float | None = None,
    camera: CameraParams | None = None,
) -> int:
    """Simulate the trial ``(config, seed)`` again and write its video (20 fps = the IMU
    rate, real time) to ``path``; the same seed gives the same trial as
    :func:`paddysim.trial.run.run_trial`.  ``t_start_s``/``t_end_s`` (s) cut a clip.

    Returns the number of frames written.  Raises :class:`RenderUnavailable` (no GL
    backend), ModuleNotFoundError (no imageio) or
    :class:`~paddysim.errors.SimulationDiverged`.
    """
    from paddysim.physics.simulator import Simulator

    sim = Simulator(config.scene_params(), imu=config.imu, randomization=config.randomization)
    with TrialRenderer(sim.model, width=width, height=height, camera=camera) as r:
        frames = trial_frames(sim, config, seed, r, t_start_s=t_start_s, t_end_s=t_end_s)
        return write_video(path, frames, fps=config.imu.rate_hz)


def video_or_usage_error(config: TrialConfig, seed: int, path: str | Path) -> int:
    """:func:`render_trial_video` for a command line: a missing imageio or GL backend and
    an unwritable file become one-line :class:`~paddysim.errors.UsageError` s."""
    from paddysim.errors import UsageError

    try:
        return render_trial_video(config, seed, path)
    except (ModuleNotFoundError, RenderUnavailable) as exc:
        raise UsageError(f"--video {path}: {exc}") from None
    except OSError as exc:
        raise UsageError(f"--video {path}: cannot write: {exc.strerror or exc}") from None
