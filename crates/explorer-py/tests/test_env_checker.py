"""Gymnasium's own checker on every reward x level x observation combination."""

from __future__ import annotations

import warnings

import explorer_gym
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

REWARDS = ["distance", "facing", "pure"]
LEVELS = [0, 1, 2, 3]
OBS = ["paper", "pos,vel,target,track,time", "pos,vel,goal,track,time,search"]


@pytest.mark.parametrize("obs", OBS)
@pytest.mark.parametrize("level", LEVELS)
@pytest.mark.parametrize("reward", REWARDS)
def test_check_env(reward: str, level: int, obs: str) -> None:
    env = gym.make("Explorer-v0", level=level, reward=reward, obs=obs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any checker warning fails the test
        check_env(env.unwrapped, skip_render_check=not explorer_gym.HAS_RENDERER)
    env.close()


def test_spaces_have_the_true_bounds() -> None:
    env = gym.make("Explorer-v0")
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    box = env.observation_space
    assert box.dtype == np.float32 and box.shape == (9,)
    np.testing.assert_array_equal(box.low, [0, 0, 0, -1, -1, -1, -3, -3, -5])
    np.testing.assert_array_equal(box.high, [1, 1, 1, 1, 1, 1, 3, 3, 5])
    full = gym.make("Explorer-v0", obs="pos,vel,target,track,time").observation_space
    assert full.shape == (12,)
    np.testing.assert_array_equal(full.low[9:], [0, 0, 0])
    np.testing.assert_array_equal(full.high[9:], [1, 1, 1])


@pytest.mark.parametrize("level, steps", [(0, 400), (1, 800), (2, 2000), (3, 4000)])
def test_a_full_episode_stays_in_the_space_and_truncates_at_t(level: int, steps: int) -> None:
    env = gym.make("Explorer-v0", level=level, obs="pos,vel,target,track,time")
    obs, info = env.reset(seed=level)
    # Circle in place (constant hard turn) so that the UCAV neither wins nor hits a wall often.
    for t in range(1, steps + 1):
        obs, reward, terminated, truncated, info = env.step(np.array([1.0, 0.0], np.float32))
        assert env.observation_space.contains(obs)
        assert np.isfinite(reward)
        if terminated:
            assert info["collision"] and info["outcome"] == "win"
            return
        assert truncated == (t == steps)
    assert info["step"] == steps
    assert info["outcome"] in ("track", "miss")
    assert info["summary"]["steps"] == steps
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, np.float32))


def test_seeding_contract() -> None:
    env = gym.make("Explorer-v0")
    a, _ = env.reset(seed=7)
    b, _ = env.reset()
    c, _ = env.reset(seed=7)
    d, _ = env.reset()
    np.testing.assert_array_equal(a, c)
    np.testing.assert_array_equal(b, d)
    assert not np.array_equal(a, b)
    # An unseeded first reset is random (seeded from entropy), as Gymnasium expects.
    first = [gym.make("Explorer-v0").reset()[0] for _ in range(3)]
    assert not all(np.array_equal(first[0], f) for f in first[1:])


def test_explicit_initial_state() -> None:
    env = gym.make("Explorer-v0")
    options = {"ucav": (1.0, -2.0, 4.0), "heading": (0.5, 0.1), "station": (3.0, 2.0, 5.0)}
    obs, info = env.reset(seed=0, options=options)
    state = env.unwrapped.state
    assert state["ucav"] == (1.0, -2.0, 4.0)
    assert state["station"] == (3.0, 2.0, 5.0)
    np.testing.assert_allclose(np.linalg.norm(state["velocity"]), 0.3)
    np.testing.assert_allclose(
        obs[:3], [(1 + 7.5) / 15, (-2 + 7.5) / 15, (4 - 0.5) / 7.5], rtol=1e-6
    )
    assert info["step"] == 0
    obs, info = env.reset(options={**options, "speed": 0.1})
    np.testing.assert_allclose(np.linalg.norm(env.unwrapped.state["velocity"]), 0.1)


def test_win_ends_with_terminated_and_the_bonus() -> None:
    env = gym.make("Explorer-v0")
    # Station 0.5 km straight ahead (phi = 0, theta = 0): flying straight rams it.
    env.reset(seed=0, options={"ucav": (0, 0, 4), "heading": (0, 0), "station": (0.5, 0, 4)})
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(np.zeros(2, np.float32))
        if terminated:
            break
    assert terminated and not truncated
    assert info["collision"] and info["bonus"] == 100.0 and reward > 99
    assert info["outcome"] == "win" and info["summary"]["outcome"] == "win"


def test_track_end_rule() -> None:
    env = gym.make("Explorer-v0", track_end_cycles=3)
    env.reset(seed=0, options={"ucav": (0, 0, 4), "heading": (np.pi, 0), "station": (1.0, 0, 4)})
    results = [env.step(np.array([1.0, 0.0], np.float32)) for _ in range(3)]
    assert [r[2] for r in results] == [False, False, True]
    assert results[-1][4]["outcome"] == "track"


def test_make_vec_uses_the_native_batch() -> None:
    envs = gym.make_vec("Explorer-v0", num_envs=3, level=1)
    assert isinstance(envs.unwrapped, explorer_gym.VectorEnv)
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (3, 9)
    envs.close()


def test_deepcopy_continues_identically() -> None:
    import copy

    env = gym.make("Explorer-v0")
    env.reset(seed=3)
    for _ in range(20):
        env.step(np.array([0.2, -0.1], np.float32))
    twin = copy.deepcopy(env)
    for _ in range(50):
        a = np.array([0.5, 0.3], np.float32)
        out, twin_out = env.step(a), twin.step(a)
        np.testing.assert_array_equal(out[0], twin_out[0])
        assert out[1] == twin_out[1]
    assert env.unwrapped.state == twin.unwrapped.state
