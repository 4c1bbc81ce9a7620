"""paddysim: a MuJoCo testbed for collision detection of small paddy-field robots.

Importing the package registers its Gymnasium environments (the convention of
``ale_py`` and ``gymnasium_robotics``), so ``gym.make("paddysim/RidgeCrossing-v0")``
works after ``import paddysim``.  Registration stores an entry-point string only; the
environment's module (MuJoCo, the detector) is imported by the first ``gym.make``.
Importing Gymnasium itself costs about 0.2 s (it imports numpy), which the command line
(``paddysim --version``, ``--help``) does not need: when Gymnasium is not imported yet,
registration waits for its import (:class:`_RegisterOnImport`, a one-shot import hook),
so ``import paddysim; import gymnasium; gym.make(...)`` works as before.  (Gymnasium 1.x
no longer loads ``gymnasium.envs`` entry points, so a packaging entry point would not do.)

Headless machines: when no display is set and ``MUJOCO_GL`` is unset, this sets
``MUJOCO_GL=egl`` so that MuJoCo's offscreen renderer works.  MuJoCo reads the variable
when it is first imported, and every paddysim module imports this package first.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from typing import Any

__version__ = "0.1.0"

#: Gymnasium id of the ridge-crossing task (:mod:`paddysim.envs.ridge_crossing`).
RIDGE_CROSSING_ID = "paddysim/RidgeCrossing-v0"
_RIDGE_CROSSING_ENTRY = "paddysim.envs.ridge_crossing:RidgeCrossingEnv"
#: ``gym.make_vec(RIDGE_CROSSING_ID, n, vectorization_mode="vector_entry_point")``: the
#: grouped vector env (:func:`paddysim.envs.vector.make_grouped_vector_env`).
_RIDGE_CROSSING_VECTOR_ENTRY = "paddysim.envs.vector:make_grouped_vector_env"
#: Gymnasium id of the decision-level task (:mod:`paddysim.envs.decision_task`).
RIDGE_DECISION_ID = "paddysim/RidgeDecision-v0"
_RIDGE_DECISION_ENTRY = "paddysim.envs.decision_task:make_decision_env"
#: Steps of ``TimeLimit`` (= :data:`paddysim.envs.task.MAX_EPISODE_STEPS`, kept here so
#: that registration imports nothing): 50 s at 20 Hz.
_MAX_EPISODE_STEPS = 1000


def _default_gl_backend() -> None:
    """Use EGL for MuJoCo's renderer on a Linux machine without a display (if unset)."""
    headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if sys.platform.startswith("linux") and headless and "mujoco" not in sys.modules:
        os.environ.setdefault("MUJOCO_GL", "egl")


def _register_envs() -> None:
    """Register the Gymnasium environments (idempotent)."""
    import gymnasium

    if RIDGE_CROSSING_ID not in gymnasium.registry:
        gymnasium.register(
            id=RIDGE_CROSSING_ID,
            entry_point=_RIDGE_CROSSING_ENTRY,
            vector_entry_point=_RIDGE_CROSSING_VECTOR_ENTRY,
            max_episode_steps=_MAX_EPISODE_STEPS,
        )
    if RIDGE_DECISION_ID not in gymnasium.registry:
        gymnasium.register(id=RIDGE_DECISION_ID, entry_point=_RIDGE_DECISION_ENTRY)


class _RegisterOnImport:
    """A one-shot import hook (a :class:`importlib.abc.MetaPathFinder`, not derived from it:
    importing ``importlib.abc`` costs 30 ms): when ``gymnasium`` is first imported, let the
    normal finders find it, run its module, then register the environments."""

    def find_spec(self, name, path=None, target=None):  # type: ignore[no-untyped-def]
        if name != "gymnasium":
            return None
        sys.meta_path.remove(self)  # one shot; the finders below find the real module
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.loader is not None:
            spec.loader = _RegisteringLoader(spec.loader)
        return spec


class _RegisteringLoader:
    """Gymnasium's own loader, with :func:`_register_envs` after the module ran."""

    def __init__(self, loader: Any) -> None:
        self._loader = loader

    def create_module(self, spec):  # type: ignore[no-untyped-def]
        return self._loader.create_module(spec)

    def exec_module(self, module) -> None:  # type: ignore[no-untyped-def]
        self._loader.exec_module(module)
        _register_envs()

    def __getattr__(self, name: str) -> object:  # get_resource_reader, get_data, ...
        return getattr(self._loader, name)


def _register_envs_when_imported() -> None:
    """Register now when Gymnasium is imported already, else when it is first imported."""
    if "gymnasium" in sys.modules:
        _register_envs()
    elif not any(isinstance(f, _RegisterOnImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _RegisterOnImport())


from paddysim.engine import pin_cpu_kernels  # noqa: E402 (before anything imports numpy)

pin_cpu_kernels()
_default_gl_backend()
_register_envs_when_imported()
