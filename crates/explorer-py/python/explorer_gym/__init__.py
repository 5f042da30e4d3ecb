"""Explorer from Python: the game as a Gymnasium environment and a native vector environment.

Importing this package registers ``Explorer-v0`` with Gymnasium::

    import gymnasium as gym
    import explorer_gym

    env = gym.make("Explorer-v0", level=0, reward="facing", obs="paper")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

    envs = explorer_gym.VectorEnv(64, level=0, threads=2)   # or gym.make_vec("Explorer-v0", 64)
    obs, infos = envs.reset(seed=0)

See :mod:`explorer_gym.env` for the spaces, rewards and episode rules and
:mod:`explorer_gym.vector` for the batch's autoreset semantics.
"""

from __future__ import annotations

import gymnasium as gym

from . import _explorer
from .env import ExplorerEnv
from .vector import VectorEnv

__all__ = ["ExplorerEnv", "VectorEnv", "ENV_ID", "HAS_RENDERER", "__version__"]

__version__: str = _explorer.__version__

#: The Gymnasium id registered on import.
ENV_ID = "Explorer-v0"

#: Whether ``render_mode="rgb_array"`` is available in this build.
HAS_RENDERER: bool = _explorer.RENDERER is not None

if ENV_ID not in gym.registry:
    gym.register(
        id=ENV_ID,
        entry_point="explorer_gym.env:ExplorerEnv",
        vector_entry_point="explorer_gym.vector:VectorEnv",
    )
