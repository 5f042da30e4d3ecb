"""``VectorEnv``: a batch of Explorer games stepped natively (``explorer_game::VecEnv``).

Stepping releases the GIL and, with ``threads > 1``, runs the environments on a Rust
thread pool; observations, rewards, flags and infos come back as numpy arrays built in
Rust, with no Python loop over environments.

Autoreset is Gymnasium's ``AutoresetMode.SAME_STEP`` (declared in ``metadata``): an
environment that terminates or truncates is reset inside the same ``step`` call. Its
row of the returned observations is then the first observation of the new episode, the
rewards and flags describe the finished step, ``infos["final_obs"][i]`` (an object
array, ``None`` for environments that did not finish) holds the last observation and
``infos["final_info"]`` the last info (with ``outcome`` and ``summary``), with masks
``infos["_final_obs"]`` and ``infos["_final_info"]``; the other entries of ``infos`` are
those of the new episode. This is exactly what
``gymnasium.vector.SyncVectorEnv(..., autoreset_mode=AutoresetMode.SAME_STEP)`` returns
for single ``Explorer-v0`` environments, which the tests check.

Seeds: ``reset(seed=s)`` seeds environment ``i`` with ``s + i``, as Gymnasium's vector
environments do (a list ``[s, s+1, ...]`` is accepted too; other per-environment lists are
not, the native batch has one seed); the first unseeded reset draws ``s`` from
``self.np_random``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from . import _explorer
from .env import _seed, game_kwargs

__all__ = ["VectorEnv"]


def _consecutive(seeds: list[Any] | tuple[Any, ...], num_envs: int) -> int | None:
    """The first seed of a per-environment seed list, which must be ``s, s+1, ...``."""
    if len(seeds) != num_envs:
        raise ValueError(f"got {len(seeds)} seeds for {num_envs} environments")
    if all(s is None for s in seeds):
        return None
    first = seeds[0]
    if not isinstance(first, (int, np.integer)) or list(seeds) != [
        first + i for i in range(num_envs)
    ]:
        raise ValueError(
            f"per-environment seeds {list(seeds)!r} are not supported: the native batch seeds "
            "environment i with seed + i, so pass one int (or the list s, s+1, ...)"
        )
    return int(first)


class VectorEnv(gym.vector.VectorEnv):
    """``num_envs`` Explorer games in one native batch.

    Args:
        num_envs: number of environments (>= 1).
        level, reward, obs, bodies, collision, track_end_cycles, spawn_distance: the game,
            as for ``gymnasium.make("Explorer-v0", ...)``.
        threads: threads stepping the batch (1: the calling thread, with the GIL
            released).
        render_mode: only None is supported (render single environments instead).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int,
        level: int = 0,
        reward: str = "facing",
        obs: str = "paper",
        bodies: str = "table1",
        collision: str = "swept",
        track_end_cycles: int | None = None,
        spawn_distance: tuple[float, float] | None = None,
        threads: int = 1,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError(
                f"render_mode {render_mode!r} is not supported by the native VectorEnv; "
                'render a single gymnasium.make("Explorer-v0", render_mode="rgb_array")'
            )
        for name, value, least in (("num_envs", num_envs, 1), ("threads", threads, 1)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
                raise ValueError(f"invalid argument `{name}`: {value!r}; use an int >= {least}")
        self._batch = _explorer.VecEnv(
            int(num_envs),
            seed=0,
            threads=int(threads),
            **game_kwargs(level, reward, obs, bodies, collision, track_end_cycles, spawn_distance),
        )
        self.num_envs = int(num_envs)
        self.render_mode = None
        self.metadata = dict(self.metadata)
        low, high = self._batch.obs_bounds
        self.single_observation_space = spaces.Box(
            np.array(low, dtype=np.float32), np.array(high, dtype=np.float32), dtype=np.float32
        )
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._seeded = False

    @property
    def threads(self) -> int:
        """Threads stepping the batch."""
        return self._batch.threads

    @property
    def max_steps(self) -> int:
        """Episode length ``T`` in steps."""
        return self._batch.max_steps

    @property
    def config(self) -> str:
        """The game configuration, as one line of text."""
        return self._batch.config

    def reset(
        self,
        *,
        seed: int | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every environment; environment ``i`` gets seed ``seed + i``."""
        if isinstance(seed, (list, tuple)):
            seed = _consecutive(seed, self.num_envs)
        if seed is not None and not isinstance(seed, (int, np.integer)):
            raise ValueError(
                f"seed must be an int or None, got {seed!r}; the native batch seeds "
                "environment i with seed + i"
            )
        if options:
            raise ValueError(
                f"reset options {sorted(options)} are not supported by the native VectorEnv; "
                'start explicit states with single gymnasium.make("Explorer-v0") environments'
            )
        game_seed = None if seed is None else _seed(seed)
        super().reset(seed=seed)
        if game_seed is None and not self._seeded:
            game_seed = int(self.np_random.integers(0, 2**63))
        self._seeded = True
        return self._batch.reset(seed=game_seed)

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every environment with its ``(rotation, pitch)`` row of ``actions``."""
        if not self._seeded:
            raise gym.error.ResetNeeded(
                "step() before reset(): call envs.reset(seed=...) to start the episodes"
            )
        a = np.ascontiguousarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, 2):
            raise ValueError(
                f"actions must have shape ({self.num_envs}, 2), one (rotation, pitch) pair "
                f"per environment, got shape {a.shape}"
            )
        return self._batch.step(a)

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release: the batch is freed with the object."""
