"""paddysim: a MuJoCo testbed for collision detection of small paddy-field robots.

Importing the package registers its Gymnasium environments (the convention of
``ale_py`` and ``gymnasium_robotics``), so ``gym.make("paddysim/RidgeCrossing-v0")``
works after ``import paddysim``.  Registration stores an entry-point string only; the
environment's module (MuJoCo, the detector) is imported by the first ``gym.make``.

Headless machines: when no display is set and ``MUJOCO_GL`` is unset, this sets
``MUJOCO_GL=egl`` so that MuJoCo's offscreen renderer works.  MuJoCo reads the variable
when it is first imported, and every paddysim module imports this package first.
"""

from __future__ import annotations

import os
import sys

__version__ = "0.1.0"

#: Gymnasium id of the ridge-crossing task (:mod:`paddysim.envs.ridge_crossing`).
RIDGE_CROSSING_ID = "paddysim/RidgeCrossing-v0"
_RIDGE_CROSSING_ENTRY = "paddysim.envs.ridge_crossing:RidgeCrossingEnv"


def _default_gl_backend() -> None:
    """Use EGL for MuJoCo's renderer on a Linux machine without a display (if unset)."""
    headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if sys.platform.startswith("linux") and headless and "mujoco" not in sys.modules:
        os.environ.setdefault("MUJOCO_GL", "egl")


def _register_envs() -> None:
    """Register the Gymnasium environments (idempotent)."""
    import gymnasium

    if RIDGE_CROSSING_ID not in gymnasium.registry:
        gymnasium.register(id=RIDGE_CROSSING_ID, entry_point=_RIDGE_CROSSING_ENTRY)


from paddysim.engine import pin_cpu_kernels  # noqa: E402 (before anything imports numpy)

pin_cpu_kernels()
_default_gl_backend()
_register_envs()
