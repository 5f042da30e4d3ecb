"""The native VectorEnv equals N single environments under SAME_STEP autoreset."""

from __future__ import annotations

import explorer_gym
import gymnasium as gym
import numpy as np
import pytest
from explorer_gym import ExplorerEnv, VectorEnv
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode, SyncVectorEnv

CONFIGS = [
    dict(level=0, reward="facing"),
    # Close spawns and big bodies: many wins, so termination and truncation both autoreset.
    dict(
        level=1,
        reward="distance",
        obs="pos,vel,target,track,time",
        bodies="reference",
        spawn_distance=(0.2, 1.5),
    ),
    dict(level=0, reward="pure", collision="discrete", track_end_cycles=20),
]


def reference(n: int, kwargs: dict) -> SyncVectorEnv:
    return SyncVectorEnv(
        [lambda: ExplorerEnv(**kwargs) for _ in range(n)], autoreset_mode=AutoresetMode.SAME_STEP
    )


def assert_same(a, b, what: str) -> None:
    assert data_equivalence(a, b, exact=True), f"{what} differ:\n{a}\n{b}"


@pytest.mark.parametrize("kwargs", CONFIGS, ids=["facing", "wins", "track-end"])
def test_vector_env_equals_single_envs(kwargs: dict) -> None:
    n, steps = 5, 900
    native = VectorEnv(n, **kwargs)
    sync = reference(n, kwargs)
    assert native.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert native.single_observation_space == sync.single_observation_space
    assert native.observation_space == sync.observation_space
    assert native.action_space == sync.action_space

    obs_n, info_n = native.reset(seed=123)
    obs_s, info_s = sync.reset(seed=123)
    assert_same(obs_n, obs_s, "reset observations")
    assert_same(info_n, info_s, "reset infos")
    rng = np.random.default_rng(0)
    finished = 0
    for t in range(steps):
        actions = rng.uniform(-1, 1, size=(n, 2)).astype(np.float32)
        out_n = native.step(actions)
        out_s = sync.step(actions)
        for what, a, b in zip(["obs", "rewards", "terminated", "truncated", "infos"], out_n, out_s):
            assert_same(a, b, f"step {t}: {what}")
        finished += int(np.sum(out_n[2] | out_n[3]))
    assert finished >= n  # every environment was autoreset at least once
    # A seeded reset in the middle agrees too.
    assert_same(native.reset(seed=5), sync.reset(seed=5), "second reset")


def test_autoreset_semantics() -> None:
    n = 3
    envs = VectorEnv(n, level=0)
    obs, _ = envs.reset(seed=0)
    zeros = np.zeros((n, 2), np.float32)
    for _ in range(399):
        obs, _, terminated, truncated, infos = envs.step(zeros)
        if terminated.any():
            pytest.skip("a random spawn rammed the station early")  # does not happen for seed 0
        assert "final_obs" not in infos and not truncated.any()
    last_obs = obs
    obs, rewards, terminated, truncated, infos = envs.step(zeros)
    assert truncated.all() and not terminated.any()
    # Same step: the returned observation starts the new episode...
    assert (infos["step"] == 0).all() and infos["_step"].all()
    assert "outcome" not in infos
    # ...and the finished episode's last observation and info are in final_obs/final_info.
    assert infos["_final_obs"].all() and infos["_final_info"].all()
    final = infos["final_info"]
    assert (final["step"] == 400).all()
    assert list(final["outcome"]) == [o for o in final["summary"]["outcome"]]
    for i in range(n):
        assert infos["final_obs"][i].shape == (9,) and infos["final_obs"][i].dtype == np.float32
        assert not np.array_equal(infos["final_obs"][i], obs[i])
        assert not np.array_equal(infos["final_obs"][i], last_obs[i])
    # The new episodes continue: the next step has no final entries.
    _, _, _, _, infos = envs.step(zeros)
    assert "final_obs" not in infos and (infos["step"] == 1).all()


def test_threads_do_not_change_results() -> None:
    one, two = VectorEnv(8, threads=1), VectorEnv(8, threads=2)
    assert two.threads == 2
    assert_same(one.reset(seed=9), two.reset(seed=9), "reset")
    rng = np.random.default_rng(1)
    for _ in range(450):
        a = rng.uniform(-1, 1, (8, 2))
        assert_same(one.step(a), two.step(a), "step")


def test_seeds_follow_the_vector_convention() -> None:
    envs = VectorEnv(3)
    obs, _ = envs.reset(seed=40)
    for i in range(3):
        single, _ = ExplorerEnv().reset(seed=40 + i)
        np.testing.assert_array_equal(obs[i], single)
    # Unseeded first resets are random, like Gymnasium's.
    a, _ = VectorEnv(2).reset()
    b, _ = VectorEnv(2).reset()
    assert not np.array_equal(a, b)


def test_make_vec_and_wrappers() -> None:
    envs = gym.make_vec(
        "Explorer-v0", num_envs=4, vectorization_mode="vector_entry_point", level=2, threads=2
    )
    assert isinstance(envs, explorer_gym.VectorEnv) and envs.threads == 2
    envs = gym.wrappers.vector.RecordEpisodeStatistics(envs)
    envs.reset(seed=0)
    for _ in range(2000):
        _, _, _, _, infos = envs.step(envs.action_space.sample())
    assert "episode" in infos and infos["_episode"].all()
    assert (infos["episode"]["l"] == 2000).all()
