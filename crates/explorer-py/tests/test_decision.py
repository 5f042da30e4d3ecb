"""The decision interval of ``Explorer-v0``: one step holds the action for whole cycles."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import explorer_gym  # noqa: F401  (registers Explorer-v0)


@pytest.mark.parametrize("scale", ["cycle", "second"])
def test_a_held_step_is_the_sum_of_its_cycles(scale: str) -> None:
    held = gym.make("Explorer-v0", level=3, obs="pos,vel,goal", decision_interval=1.0,
                    reward_scale=scale).unwrapped
    plain = gym.make("Explorer-v0", level=3, obs="pos,vel,goal").unwrapped
    held.reset(seed=5)
    plain.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(60):
        a = rng.uniform(-1, 1, 2).astype(np.float32)
        obs, reward, term, trunc, info = held.step(a)
        total = 0.0
        for k in range(10):
            o, r, t, u, i = plain.step(a)
            if scale == "second":
                r = (i["escape"] + i["tracking"]) * 0.1 + i["bonus"]
            total += r
            if t or u:
                break
        assert info["cycles"] == k + 1
        np.testing.assert_array_equal(obs, o)
        assert reward == pytest.approx(total, abs=1e-12)
        assert (term, trunc) == (t, u)
        if term or trunc:
            assert info["summary"] == i["summary"]
            break
    assert held.max_steps == 4000, "the game's own episode length"


@pytest.mark.parametrize("bad", [0.15, 0.0, -1.0, float("nan"), "soon"])
def test_intervals_that_are_not_whole_cycles_are_refused(bad) -> None:
    with pytest.raises(ValueError, match="decision_interval"):
        gym.make("Explorer-v0", level=3, decision_interval=bad)


def test_an_unknown_reward_scale_is_refused() -> None:
    with pytest.raises(ValueError, match="reward_scale.*cycle.*second"):
        gym.make("Explorer-v0", reward_scale="minute")


def test_velocity_actions_are_relative_to_the_flight_direction() -> None:
    """``actions="velocity"``: (0, 0) flies straight on; (0.5, 0) asks for the heading a
    quarter turn to the left of the current one, which the world-frame action says directly."""
    rel = gym.make("Explorer-v0", obs="pos,vel", actions="velocity").unwrapped
    world = gym.make("Explorer-v0", obs="pos,vel").unwrapped
    for env in (rel, world):
        env.reset(seed=3, options={"ucav": (0, 0, 4), "heading": (0.3, 0.0), "station": (6, 6, 4)})
    obs, *_ = rel.step(np.zeros(2, np.float32))
    np.testing.assert_allclose(obs[3:6], [np.cos(0.3), np.sin(0.3), 0.0], atol=1e-6)
    rel.reset(seed=3, options={"ucav": (0, 0, 4), "heading": (0.3, 0.0), "station": (6, 6, 4)})
    a, *_ = rel.step(np.array([0.5, 0.0], np.float32))
    b, *_ = world.step(np.array([(0.3 + np.pi / 2) / np.pi, 0.0]))
    np.testing.assert_allclose(a, b, atol=1e-6)
    with pytest.raises(ValueError, match="actions.*world.*velocity"):
        gym.make("Explorer-v0", actions="body")
