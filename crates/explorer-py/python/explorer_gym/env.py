"""``ExplorerEnv``: one Explorer game as a Gymnasium environment (``Explorer-v0``).

## Description

A UCAV flies under overload limits in a 15 x 15 x 7.5 km box, searches a static radar
station with a 3 km radar, tracks it through a noisy PDPS estimator and wins by ramming
it (You, Diao and Gao 2019; the binding definition is the project's SPEC.md, whose
section numbers (§) are cited below). Each step is one operating cycle tau of the level
(1, 0.5, 0.2 or 0.1 s); an episode lasts at most ``T = 400 s / tau`` steps.

## Action space

``Box(-1, 1, (2,), float32)``:

| index | meaning | range |
|---|---|---|
| 0 | rotation: desired heading ``phi = pi * a0`` | [-1, 1] |
| 1 | pitch: desired elevation ``theta = (pi/2) * a1`` | [-1, 1] |

Finite values outside the range are clipped; NaN or infinity raises ``ValueError`` and
leaves the state unchanged. Actions are used in float64, so float64 actions are exact.

## Observation space

``Box(low, high, (dim,), float32)`` made of blocks (§13), ``obs="paper"`` (Eq. 8) being
``pos,vel,target``:

| block | size | meaning | range |
|---|---|---|---|
| pos | 3 | ``((x+7.5)/15, (y+7.5)/15, (h-0.5)/7.5)`` | [0, 1] |
| vel | 3 | ``v / v_max`` | [-1, 1] |
| target | 3 | PDPS estimate minus own position, ``/15, /15, /7.5`` | x, y [-3, 3]; h [-5, 5] |
| track | 2 | track flag, quality factor Q | [0, 1] |
| time | 1 | fraction of the episode left | [0, 1] |
| search | 3 | offset to the nearest 3 km cell not yet swept (coarse memory) | as target |
| goal | 3 | target with a track, else search | as target |
| cover | 3 | offset to the next 0.72 km cell the radar has not covered for every spawn height | as target |
| fix | 3 | offset to the inverse-variance mean of the episode's PDPS estimates | as target |
| aim | 3 | fix once the station has been seen, else cover | as target |
| ahead | 4 | direction to the aim point in the flight frame (ahead, right, up), distance / 15 km | [-1, 1], [0, 1.5] |

``search``, ``goal``, ``cover``, ``fix``, ``aim`` and ``ahead`` are ours (memories computed from the
UCAV's own flight and track), not the paper's.

## Rewards

``reward = escape + tracking + bonus`` (§10): the escape penalty (Eq. 3) in [-3, 0];
the tracking reward ``distance`` (R, Eq. 4, in [-1.8, 1]), ``facing`` (R', Eq. 9, in
[-1, 1]) or ``pure`` (R'', Eq. 10, in {0, 1}); +100 on the ramming step.

## Starting state

Both bodies uniform in ``x, y in [-7.2, 7.2]``, ``h in [2.375, 6.125]`` km; the UCAV at
``v_max`` in a uniform random direction (§4). ``reset(options={"ucav": (x, y, h),
"heading": (phi, theta), "station": (x, y, h)})`` starts from an explicit state instead
(optionally with ``"speed"`` in km/s).

## Episode end

``terminated`` when the UCAV rams the station (a win), or after ``track_end_cycles``
cycles in range if that rule is on; ``truncated`` at step ``T`` (§11). The final step's
info has ``outcome`` (``"win"``, ``"track"`` or ``"miss"``) and ``summary`` (steps,
episode_return, mean_accumulated_reward (Eq. 23), bha, facing_angle, steps_in_range,
min_distance).

## Info

Every reset and step: ``step, dist, in_range, visible, detected, ucav_rcs, track, q,
hits, misses, bha, facing, escape, tracking, bonus, collision`` (scalars) and
``estimate`` (the PDPS estimate, float64 array ``(x, y, h)``), see §12.

## Arguments

``gymnasium.make("Explorer-v0", level=0, reward="facing", obs="paper",
bodies="table1", collision="swept", track_end_cycles=None, spawn_distance=None,
decision_interval=None, reward_scale="cycle", actions="world", render_mode=None)``;
``render_mode="rgb_array"`` makes ``render()`` return a uint8 array ``(600, 1050, 3)``.

``decision_interval`` (seconds, a whole multiple of tau; default: every cycle) makes one
``step`` play that many seconds of the game with the action held, as ``explorer train
--decision-interval`` does: the reward is the sum over the held cycles, the episode ends
when a cycle ends it, and the info is the last cycle's (with ``cycles``, the cycles
played). ``reward_scale="second"`` weighs each cycle's escape and tracking rewards by
``tau / 1 s`` (the win bonus in full), the learner-side scale of ``--reward-scale
second``. ``actions="velocity"`` reads the action relative to the flight direction
(heading ``psi + pi * a0``, elevation ``gamma + (pi/2) * a1``), as ``--actions velocity``.
The game itself, its metrics and ``info["summary"]`` stay the game's.

## Seeding

Gymnasium's contract: ``reset(seed=s)`` reseeds the game's own generator (ChaCha8, in
Rust) and ``reset()`` continues its stream; the first unseeded reset draws a seed from
``self.np_random``, so it is random unless seeded. The same seed and actions give the
same trajectory as ``explorer rollout`` bit for bit.

## Version history

- v0: SPEC v1. Later additions keep every earlier setting bit for bit: the observation
  blocks ``cover``, ``fix``, ``aim`` and ``ahead``; ``decision_interval``, ``reward_scale``
  and ``actions``.
"""

from __future__ import annotations

import math
from typing import Any, SupportsFloat, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _explorer

__all__ = ["ExplorerEnv", "game_kwargs", "parse_initial_state"]

_INITIAL_KEYS = ("ucav", "heading", "station")


def _numbers(value: Any, count: int, label: str) -> tuple[float, ...]:
    """``value`` as ``count`` floats; ``label`` names it in the error."""
    try:
        numbers = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{label} must be a sequence of {count} numbers, got {value!r}") from None
    if len(numbers) != count:
        raise ValueError(f"{label} must have {count} numbers, got {len(numbers)}: {value!r}")
    return numbers


InitialState = tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...], Union[float, None]]


def parse_initial_state(options: dict[str, Any] | None) -> InitialState | None:
    """The explicit initial state in ``options`` (or None), checked for shape.

    ``options`` may hold ``ucav=(x, y, h)``, ``heading=(phi, theta)`` and
    ``station=(x, y, h)`` (all three, map coordinates in km and radians) and optionally
    ``speed`` (km/s, default ``v_max``). The game checks the values themselves.
    """
    if not options:
        return None
    unknown = set(options) - {*_INITIAL_KEYS, "speed"}
    if unknown:
        raise ValueError(
            f"unknown reset option(s) {sorted(unknown)}; the options are "
            "ucav=(x, y, h), heading=(phi, theta), station=(x, y, h) and speed"
        )
    missing = [k for k in _INITIAL_KEYS if k not in options]
    if missing:
        raise ValueError(
            f"an explicit initial state needs ucav, heading and station; missing {missing}"
        )
    speed = options.get("speed")
    return (
        _numbers(options["ucav"], 3, "reset option 'ucav'"),
        _numbers(options["heading"], 2, "reset option 'heading'"),
        _numbers(options["station"], 3, "reset option 'station'"),
        None if speed is None else _numbers([speed], 1, "reset option 'speed'")[0],
    )


def _seed(seed: int) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed must be an int or None, got {seed!r}")
    seed = int(seed)
    if not 0 <= seed < 2**64:
        raise ValueError(f"seed must be in [0, 2**64), got {seed}")
    return seed


def _decisions(tau: float, interval: Any, scale: Any) -> tuple[int, float]:
    """Cycles per step and the weight of the per-cycle rewards (ValueError naming the
    argument when the interval is not a whole multiple of ``tau`` or the scale unknown)."""
    if scale not in ("cycle", "second"):
        raise ValueError(
            f"invalid argument `reward_scale`: {scale!r}; use 'cycle' (the game's) or "
            "'second' (per second of game time)"
        )
    weight = tau if scale == "second" else 1.0
    if interval is None:
        return 1, weight
    try:
        seconds = float(interval)
    except (TypeError, ValueError):
        raise ValueError(f"invalid argument `decision_interval`: {interval!r} is not a number") from None
    k = seconds / tau if np.isfinite(seconds) else float("nan")
    if not (np.isfinite(k) and k >= 1 - 1e-9 and abs(k - round(k)) <= 1e-6 * max(1.0, k)):
        raise ValueError(
            f"invalid argument `decision_interval`: {interval!r} s is not a whole multiple "
            f"of this level's cycle tau = {tau} s; use k * {tau} for a whole k >= 1"
        )
    if round(k) > 4000:
        raise ValueError(
            f"invalid argument `decision_interval`: {interval!r} s holds more than 4000 cycles"
        )
    return int(round(k)), weight


def game_kwargs(
    level: Any,
    reward: Any,
    obs: Any,
    bodies: Any,
    collision: Any,
    track_end_cycles: Any,
    spawn_distance: Any,
) -> dict[str, Any]:
    """The game arguments, checked for type (ValueError naming the argument); the game
    checks the values."""

    def whole(name: str, value: Any, what: str) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ValueError(f"invalid argument `{name}`: {value!r} is not {what}")
        return int(value)

    for name, value in (
        ("reward", reward),
        ("obs", obs),
        ("bodies", bodies),
        ("collision", collision),
    ):
        if not isinstance(value, str):
            raise ValueError(f"invalid argument `{name}`: {value!r} must be a string")
    return dict(
        level=whole("level", level, "a level; use 0, 1, 2 or 3"),
        reward=reward,
        obs=obs,
        bodies=bodies,
        collision=collision,
        track_end_cycles=None
        if track_end_cycles is None
        else whole("track_end_cycles", track_end_cycles, "a whole number of cycles >= 1, or None"),
        spawn_distance=None
        if spawn_distance is None
        else _numbers(spawn_distance, 2, "invalid argument `spawn_distance`: (min_km, max_km)"),
    )


class ExplorerEnv(gym.Env[np.ndarray, np.ndarray]):
    """The Explorer game (``Explorer-v0``); see the module docstring for the details."""

    metadata = {
        # Advertised only when the renderer is built in, so checkers do not try it.
        "render_modes": ["rgb_array"] if _explorer.RENDERER is not None else [],
        "render_fps": 30,
    }

    def __init__(
        self,
        level: int = 0,
        reward: str = "facing",
        obs: str = "paper",
        bodies: str = "table1",
        collision: str = "swept",
        track_end_cycles: int | None = None,
        spawn_distance: tuple[float, float] | None = None,
        decision_interval: float | None = None,
        reward_scale: str = "cycle",
        actions: str = "world",
        render_mode: str | None = None,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(
                f"render_mode {render_mode!r} is not supported; use None or 'rgb_array'"
            )
        if render_mode == "rgb_array" and _explorer.RENDERER is None:
            raise ValueError(
                'render_mode="rgb_array" needs the explorer-render crate, which this build '
                "of explorer_gym does not include; use render_mode=None"
            )
        self._game = _explorer.Env(
            **game_kwargs(level, reward, obs, bodies, collision, track_end_cycles, spawn_distance),
            render=render_mode == "rgb_array",
        )
        self.render_mode = render_mode
        low, high = self._game.obs_bounds
        self.observation_space = spaces.Box(
            np.array(low, dtype=np.float32), np.array(high, dtype=np.float32), dtype=np.float32
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._seeded = False
        self._cycles, self._rate_weight = _decisions(self.tau, decision_interval, reward_scale)
        if actions not in ("world", "velocity"):
            raise ValueError(
                f"invalid argument `actions`: {actions!r}; use 'world' (the game's absolute "
                "direction) or 'velocity' (relative to the flight direction)"
            )
        self._relative = actions == "velocity"

    @property
    def max_steps(self) -> int:
        """Episode length ``T`` in steps (400 / tau)."""
        return self._game.max_steps

    @property
    def tau(self) -> float:
        """Operating cycle tau in seconds."""
        return self._game.tau

    @property
    def config(self) -> str:
        """The game configuration, as one line of text."""
        return self._game.config

    @property
    def state(self) -> dict[str, Any]:
        """The full game state (UCAV map position, geocentric velocity, station, track...)."""
        return self._game.state()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; see the module docstring for ``seed`` and ``options``."""
        game_seed = None if seed is None else _seed(seed)
        initial = parse_initial_state(options)
        super().reset(seed=seed)
        if game_seed is None and not self._seeded:
            game_seed = int(self.np_random.integers(0, 2**63))
        obs, info = self._game.reset(seed=game_seed, initial=initial)
        self._seeded = True
        return obs, info

    def step(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Play one cycle with ``action = (rotation, pitch)``."""
        if not self._seeded:
            raise gym.error.ResetNeeded(
                "step() before reset(): call env.reset(seed=...) to start an episode"
            )
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,) (rotation, pitch), got shape {a.shape}")
        if self._cycles == 1 and self._rate_weight == 1.0 and not self._relative:
            return self._game.step(float(a[0]), float(a[1]))
        total = 0.0
        for cycle in range(1, self._cycles + 1):
            g = self._relative_action(a) if self._relative else a
            obs, reward, terminated, truncated, info = self._game.step(float(g[0]), float(g[1]))
            if self._rate_weight != 1.0:
                reward = (info["escape"] + info["tracking"]) * self._rate_weight + info["bonus"]
            total += reward
            if terminated or truncated:
                break
        info["cycles"] = cycle
        return obs, total, terminated, truncated, info

    def _relative_action(self, a: np.ndarray) -> tuple[float, float]:
        """The game's action for ``a`` relative to the flight direction (as
        ``explorer_game::motion::relative_action``)."""
        x, y, z = self._game.state()["axis"]
        psi, gamma = math.atan2(y, x), math.asin(max(-1.0, min(1.0, z)))
        heading = psi + math.pi * max(-1.0, min(1.0, float(a[0])))
        if heading > math.pi:
            heading -= 2 * math.pi
        elif heading < -math.pi:
            heading += 2 * math.pi
        elevation = gamma + math.pi / 2 * max(-1.0, min(1.0, float(a[1])))
        elevation = max(-math.pi / 2, min(math.pi / 2, elevation))
        return heading / math.pi, elevation / (math.pi / 2)

    def render(self) -> np.ndarray | None:
        """The current frame as a uint8 array (600, 1050, 3) with ``render_mode="rgb_array"``."""
        if self.render_mode is None:
            gym.logger.warn(
                "render() was called without a render mode; make the environment with "
                'gymnasium.make("Explorer-v0", render_mode="rgb_array")'
            )
            return None
        return self._game.render()


# help(ExplorerEnv) shows the environment's full documentation (Gymnasium's layout).
ExplorerEnv.__doc__ = __doc__
