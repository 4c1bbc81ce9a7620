"""Gymnasium environments on the paddysim simulator.

Importing this package registers them::

    import gymnasium as gym
    import paddysim.envs  # noqa: F401  (registers "paddysim/RidgeCrossing-v0")

    env = gym.make("paddysim/RidgeCrossing-v0", ridge_height_range_m=(0.0, 0.07))

or without the import: ``gym.make("paddysim.envs:paddysim/RidgeCrossing-v0")``.
The time limit is the environment's own (``time_limit_s``), so no ``TimeLimit`` wrapper
is registered.
"""

from __future__ import annotations

import gymnasium

from paddysim.envs.ridge_crossing import RidgeCrossingEnv, RidgeCrossingParams

RIDGE_CROSSING_ID = "paddysim/RidgeCrossing-v0"

if RIDGE_CROSSING_ID not in gymnasium.registry:
    gymnasium.register(
        id=RIDGE_CROSSING_ID,
        entry_point="paddysim.envs.ridge_crossing:RidgeCrossingEnv",
    )

__all__ = ["RIDGE_CROSSING_ID", "RidgeCrossingEnv", "RidgeCrossingParams"]
