"""Pictures of ``paddysim/RidgeCrossing-v0``: the offscreen frame and the viewer window.

``rgb_array`` frames come from :class:`paddysim.physics.render.TrialRenderer` (a side camera
tracking the robot); ``human`` opens MuJoCo's passive viewer, offered only where a display
exists (the viewer exits the process without one).  Both are made at the first use and
remade when the simulator's model changes.  :data:`RENDERING_DOC` is the "Rendering"
section of the env's docstring.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from numpy.typing import NDArray

from paddysim.physics.simulator import Simulator

#: The "Rendering" section of ``RidgeCrossingEnv.__doc__``.
RENDERING_DOC = """\
## Rendering

``render_mode="rgb_array"``: :meth:`render` returns an RGB frame (``height`` x
``width`` x 3, uint8) from a camera that tracks the robot (:mod:`paddysim.physics.render`;
MuJoCo's offscreen renderer, EGL by default on a machine without a display).
``"depth_array"``: the same view's depth (``height`` x ``width``, float32, m from the
camera).  ``camera`` chooses the view: ``"side"`` (default: the ridge and the water line
from the tank's side), ``"chase"`` (from behind and above the robot) or ``"top"``
(straight down), or a :class:`paddysim.physics.render.CameraParams` of your own.
``"human"`` (listed in ``metadata["render_modes"]`` only when ``DISPLAY`` or
``WAYLAND_DISPLAY`` is set): a MuJoCo viewer window, refreshed by each :meth:`render`.
``metadata["render_fps"]`` is the IMU rate (20).  No GL backend: a one-line
``RenderUnavailable`` naming ``MUJOCO_GL`` at the first :meth:`render`."""


def render_modes() -> list[str]:
    """Render modes this machine supports: rgb_array and depth_array always, human with a
    display."""
    has_display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    offscreen = ["rgb_array", "depth_array"]
    return ["human", *offscreen] if has_display else offscreen


def check_render_arguments(
    render_mode: str | None, modes: list[str], width: int, height: int
) -> None:
    """ValueError naming the problem with ``render_mode`` (one of ``modes`` or None) or the
    frame size ``width`` x ``height`` (positive integers, pixels)."""
    if render_mode == "human" and "human" not in modes:
        raise ValueError(
            "render_mode='human' needs a display (DISPLAY or WAYLAND_DISPLAY is unset); "
            "use 'rgb_array' or 'depth_array'"
        )
    if render_mode is not None and render_mode not in modes:
        raise ValueError(
            f"render_mode must be None, 'rgb_array', 'depth_array' or 'human', got {render_mode!r}"
        )
    if not (isinstance(width, int) and isinstance(height, int) and width > 0 and height > 0):
        raise ValueError(f"width and height must be positive integers, got {width}x{height}")


class EnvView:
    """The env's renderer (``rgb_array``) and viewer (``human``), ``width`` x ``height``
    pixels."""

    def __init__(self, width: int, height: int, camera: Any = "side") -> None:
        from paddysim.physics.render import camera_params

        self.width, self.height = width, height
        self.camera = camera_params(camera)  # ValueError naming the presets
        self._renderer: Any = None  # paddysim.physics.render.TrialRenderer, made at the first frame
        self._viewer: Any = None  # mujoco.viewer handle ("human")
        self._viewer_model: Any = None

    def _offscreen(self, sim: Simulator) -> Any:
        """The offscreen renderer of ``sim``'s model (made at the first use, remade when the
        model changes)."""
        from paddysim.physics.render import TrialRenderer

        if self._renderer is None or self._renderer.model is not sim.model:
            if self._renderer is not None:
                self._renderer.close()
            self._renderer = TrialRenderer(
                sim.model, width=self.width, height=self.height, camera=self.camera
            )
        return self._renderer

    def frame(self, sim: Simulator) -> NDArray[np.uint8]:
        """The current RGB frame of ``sim`` (height x width x 3, uint8)."""
        return self._offscreen(sim).frame(sim.data)

    def depth(self, sim: Simulator) -> NDArray[np.float32]:
        """The current depth image of ``sim`` (height x width, float32, m)."""
        return self._offscreen(sim).depth(sim.data)

    def show(self, sim: Simulator) -> None:
        """Open (or refresh) the MuJoCo viewer window on ``sim``."""
        if self._viewer is not None and self._viewer_model is not sim.model:
            self._viewer.close()
            self._viewer = None
        if self._viewer is None:
            import mujoco.viewer

            self._viewer = mujoco.viewer.launch_passive(sim.model, sim.data)
            self._viewer_model = sim.model
        self._viewer.sync()

    def close(self) -> None:
        """Release the renderer and the viewer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
