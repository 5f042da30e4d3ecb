"""render_mode="rgb_array": frames from the explorer-render crate, and RecordVideo."""

from __future__ import annotations

import explorer_gym
import gymnasium as gym
import numpy as np
import pytest
from explorer_gym import VectorEnv

pytestmark = pytest.mark.skipif(
    not explorer_gym.HAS_RENDERER, reason="this build of explorer_gym has no renderer"
)

WIN = {"ucav": (0.0, 0.0, 4.0), "heading": (0.0, 0.0), "station": (1.5, 0.0, 4.0)}


def test_render_returns_the_frame() -> None:
    env = gym.make("Explorer-v0", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (600, 1050, 3) and first.dtype == np.uint8
    for _ in range(10):
        env.step(np.array([0.5, 0.0], np.float32))
    later = env.render()
    assert later.shape == (600, 1050, 3)
    assert not np.array_equal(first, later)
    assert later.std() > 5  # a picture, not a blank frame


def test_render_without_a_mode_warns_and_returns_none() -> None:
    env = gym.make("Explorer-v0")
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_rgb_array_list_collects_frames() -> None:
    env = gym.make("Explorer-v0", render_mode="rgb_array_list")
    env.reset(seed=0, options=WIN)
    for _ in range(3):
        env.step(np.zeros(2, np.float32))
    frames = env.render()
    assert len(frames) == 4 and all(f.shape == (600, 1050, 3) for f in frames)


def test_check_env_with_rendering() -> None:
    from gymnasium.utils.env_checker import check_env

    check_env(gym.make("Explorer-v0", render_mode="rgb_array").unwrapped)


def test_vector_env_refuses_render_modes() -> None:
    with pytest.raises(ValueError, match="render"):
        VectorEnv(2, render_mode="rgb_array")


def test_record_video_writes_a_file(tmp_path) -> None:
    # RecordVideo encodes with moviepy, an optional dependency (pip install moviepy);
    # .ci/run installs it when it can. Without it this test is skipped.
    pytest.importorskip("moviepy", reason="RecordVideo needs moviepy, which is not installed")
    env = gym.make("Explorer-v0", render_mode="rgb_array")
    env = gym.wrappers.RecordVideo(
        env, str(tmp_path / "videos"), episode_trigger=lambda e: True, disable_logger=True
    )
    env.reset(seed=0, options=WIN)
    terminated = truncated = False
    steps = 0
    while not (terminated or truncated):
        _, _, terminated, truncated, _ = env.step(np.zeros(2, np.float32))
        steps += 1
    env.close()
    assert terminated and steps <= 6
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
