"""Bad arguments raise ValueError with a message that says what to pass instead."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from explorer_gym import VectorEnv

BAD_MAKE = [
    (dict(level=4), r"`level`.*use 0, 1, 2 or 3"),
    (dict(level=-1), r"`level`.*use 0, 1, 2 or 3"),
    (dict(level="easy"), r"`level`"),
    (dict(level=1.0), r"`level`"),
    (dict(reward="fast"), r"`reward`.*distance, facing or pure"),
    (dict(reward=3), r"`reward`.*must be a string"),
    (dict(obs=None), r"`obs`.*must be a string"),
    (dict(obs="pos,speed"), r"`obs`.*unknown block \"speed\""),
    (dict(obs="pos,pos"), r"`obs`.*appears twice"),
    (dict(obs="grid"), r"`obs`.*grid-cell"),
    (dict(bodies="huge"), r"`bodies`.*table1 or reference"),
    (dict(collision="maybe"), r"`collision`.*swept or discrete"),
    (dict(track_end_cycles=0), r"`track_end_cycles`.*at least 1"),
    (dict(track_end_cycles=-3), r"`track_end_cycles`"),
    (dict(track_end_cycles=2.5), r"`track_end_cycles`.*whole number"),
    (dict(spawn_distance=(2.0, 1.0)), r"`spawn_distance`"),
    (dict(spawn_distance=(1.0,)), r"`spawn_distance`: \(min_km, max_km\) must have 2 numbers"),
    (dict(render_mode="ansi"), r"render_mode .ansi. is not supported"),
]


@pytest.mark.filterwarnings("ignore:.*render_mode")
@pytest.mark.parametrize("kwargs, message", BAD_MAKE, ids=[str(k) for k, _ in BAD_MAKE])
def test_bad_make_arguments(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        gym.make("Explorer-v0", **kwargs)
    if "render_mode" not in kwargs:
        with pytest.raises(ValueError, match=message):
            VectorEnv(2, **kwargs)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_actions_raise_and_leave_the_state(bad: float) -> None:
    env = gym.make("Explorer-v0")
    env.reset(seed=0)
    before = env.unwrapped.state
    with pytest.raises(ValueError, match="not finite"):
        env.step(np.array([0.0, bad], np.float32))
    assert env.unwrapped.state == before
    env.step(np.array([0.0, 0.0], np.float32))  # still usable


def test_vector_nan_action_names_the_environment() -> None:
    envs = VectorEnv(3)
    obs, _ = envs.reset(seed=0)
    actions = np.zeros((3, 2))
    actions[2, 1] = np.nan
    with pytest.raises(ValueError, match="environment 2.*not finite"):
        envs.step(actions)
    out = envs.step(np.zeros((3, 2)))  # nothing moved, still usable
    assert (out[4]["step"] == 1).all()


@pytest.mark.parametrize("shape", [(2, 2), (3,), (3, 3)])
def test_vector_wrong_action_shape(shape) -> None:
    envs = VectorEnv(3)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(3, 2\)"):
        envs.step(np.zeros(shape))


def test_single_wrong_action_shape() -> None:
    env = gym.make("Explorer-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        env.step(np.zeros(3))


@pytest.mark.parametrize(
    "options, message",
    [
        (
            {"ucav": (9.0, 0.0, 4.0), "heading": (0, 0), "station": (0, 0, 4)},
            "outside the mission box",
        ),
        (
            {"ucav": (0.0, 0.0, 0.1), "heading": (0, 0), "station": (0, 0, 4)},
            "outside the mission box",
        ),
        ({"ucav": (0, 0, 4), "heading": (float("nan"), 0), "station": (1, 0, 4)}, "heading"),
        ({"ucav": (0, 0, 4), "heading": (0, 0), "station": (1, 0, 4), "speed": 1.0}, "speed"),
        ({"ucav": (0, 0, 4), "station": (1, 0, 4)}, "missing \\['heading'\\]"),
        ({"ucav": (0, 0), "heading": (0, 0), "station": (1, 0, 4)}, "'ucav' must have 3 numbers"),
        ({"ucav": (0, 0, 4), "heading": (0, 0), "station": (1, 0, 4), "speed": "x"}, "'speed'"),
        (
            {"ucav": (0, 0, 4), "heading": (0, 0), "station": (1, 0, 4), "wind": 3},
            "unknown reset option",
        ),
    ],
)
def test_bad_initial_states(options: dict, message: str) -> None:
    env = gym.make("Explorer-v0")
    with pytest.raises(ValueError, match=message):
        env.reset(seed=0, options=options)


@pytest.mark.parametrize("seed", [-1, 2**64, 1.5, "7"])
def test_bad_seeds(seed) -> None:
    with pytest.raises(ValueError, match="seed"):
        gym.make("Explorer-v0").reset(seed=seed)
    with pytest.raises(ValueError, match="seed"):
        VectorEnv(2).reset(seed=seed)


@pytest.mark.parametrize("kwargs", [dict(num_envs=0), dict(num_envs=2, threads=0)])
def test_bad_vector_arguments(kwargs: dict) -> None:
    with pytest.raises(ValueError, match="num_envs|threads"):
        VectorEnv(**kwargs)


def test_vector_reset_options_are_refused() -> None:
    with pytest.raises(ValueError, match="not supported"):
        VectorEnv(2).reset(seed=0, options={"ucav": (0, 0, 4)})
    with pytest.raises(ValueError, match="per-environment seeds"):
        VectorEnv(2).reset(seed=[1, 5])
    with pytest.raises(ValueError, match="3 seeds for 2"):
        VectorEnv(2).reset(seed=[1, 2, 3])
    # The list Gymnasium's own vector envs derive from one seed is accepted.
    np.testing.assert_array_equal(VectorEnv(2).reset(seed=[4, 5])[0], VectorEnv(2).reset(seed=4)[0])


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(num_envs=10**8), r"`num_envs`.*1 to 1000000"),
        (dict(num_envs=2**62), r"`num_envs`"),
        (dict(num_envs=4, threads=100000), r"`threads`.*at most"),
    ],
)
def test_vector_env_sizes_are_bounded(kwargs: dict, message: str) -> None:
    """Issue 17: a huge batch or thread count is a ValueError, never an abort."""
    with pytest.raises(ValueError, match=message):
        VectorEnv(**kwargs)


def test_step_before_reset_raises_reset_needed() -> None:
    from explorer_gym.env import ExplorerEnv

    env = ExplorerEnv(level=0)
    with pytest.raises(gym.error.ResetNeeded, match="before reset"):
        env.step(np.zeros(2))
    env.reset(seed=1)
    env.step(np.zeros(2))
    envs = VectorEnv(2)
    with pytest.raises(gym.error.ResetNeeded, match="before reset"):
        envs.step(np.zeros((2, 2)))
    envs.reset(seed=1)
    envs.step(np.zeros((2, 2)))
