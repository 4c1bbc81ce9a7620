"""Gymnasium environments on the paddysim simulator.

``import paddysim`` registers them (see :mod:`paddysim`)::

    import gymnasium as gym
    import paddysim  # noqa: F401  (registers "paddysim/RidgeCrossing-v0")

    env = gym.make("paddysim/RidgeCrossing-v0", ridge_height_range_m=(0.0, 0.07))

The time limit is the environment's own (``time_limit_s``), so no ``TimeLimit`` wrapper
is registered.
"""

from __future__ import annotations

from paddysim import RIDGE_CROSSING_ID
from paddysim.envs.ridge_crossing import RidgeCrossingEnv, RidgeCrossingParams

__all__ = ["RIDGE_CROSSING_ID", "RidgeCrossingEnv", "RidgeCrossingParams"]
