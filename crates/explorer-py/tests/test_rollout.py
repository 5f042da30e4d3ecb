"""The Python environment replays `explorer rollout` exactly (same seed and actions)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import explorer_gym  # noqa: F401  (registers Explorer-v0)
import gymnasium as gym
import numpy as np
import pytest

CASES = [
    # (name, make kwargs, ucav, heading, station, seed, steps)
    (
        "level0-facing",
        dict(level=0, reward="facing"),
        (1.5, -2.0, 4.0),
        (0.3, 0.1),
        (3.0, -1.0, 4.5),
        7,
        400,
    ),
    (
        "level2-distance",
        dict(level=2, reward="distance", obs="pos,vel,target,track,time"),
        (-5.0, 6.0, 3.0),
        (-2.0, -0.4),
        (-3.0, 5.0, 2.5),
        11,
        300,
    ),
    (
        "level1-pure-reference-discrete",
        dict(level=1, reward="pure", bodies="reference", collision="discrete"),
        (0.0, 0.0, 4.0),
        (0.0, 0.0),
        (2.0, 0.5, 4.2),
        3,
        200,
    ),
    (
        "level3-walls",
        dict(level=3, reward="facing"),
        (7.0, 7.0, 7.8),
        (0.8, 1.2),
        (-6.0, -6.0, 3.0),
        5,
        150,
    ),
    ("level0-win", dict(level=0), (0.0, 0.0, 4.0), (0.0, 0.0), (1.2, 0.0, 4.0), 0, 50),
]

# A last-digit difference usually means the binary and the extension were built from
# different sources of the game crate.
STALE = (
    " (if only the last digits differ: is the explorer binary built from the same source as"
    " explorer_gym? rerun `cargo build --release` and `pip install ./crates/explorer-py`)"
)

COMPARED = ["x", "y", "h", "vx", "vy", "vz", "reward"]
INFO_KEYS = [
    "step",
    "dist",
    "in_range",
    "visible",
    "detected",
    "track",
    "q",
    "hits",
    "misses",
    "bha",
    "facing",
    "escape",
    "tracking",
    "bonus",
    "collision",
]


def run_rollout(
    binary: Path, tmp_path: Path, kwargs: dict, ucav, heading, station, seed, actions
) -> list[dict]:
    file = tmp_path / "actions.txt"
    file.write_text("".join(f"{a0!r},{a1!r}\n" for a0, a1 in actions))
    triple = lambda v: ",".join(repr(float(x)) for x in v)  # noqa: E731
    cmd = [
        str(binary),
        "rollout",
        "--level",
        str(kwargs.get("level", 0)),
        "--reward",
        kwargs.get("reward", "facing"),
        "--bodies",
        kwargs.get("bodies", "table1"),
        "--collision",
        kwargs.get("collision", "swept"),
        "--obs",
        kwargs.get("obs", "paper"),
        "--print-obs",
        f"--ucav={triple(ucav)}",
        f"--heading={triple(heading)}",
        f"--station={triple(station)}",
        "--seed",
        str(seed),
        "--actions",
        str(file),
    ]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return [json.loads(line) for line in out.splitlines()]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_same_trajectory_as_explorer_rollout(case, explorer_bin: Path, tmp_path: Path) -> None:
    name, kwargs, ucav, heading, station, seed, steps = case
    rng = np.random.default_rng(seed)
    # float64 actions (some outside [-1, 1], which both sides clip) survive the text file exactly.
    actions = [(float(a0), float(a1)) for a0, a1 in rng.uniform(-1.2, 1.2, size=(steps, 2))]
    if name == "level0-win":
        actions = [(0.0, 0.0)] * steps
    expected = run_rollout(explorer_bin, tmp_path, kwargs, ucav, heading, station, seed, actions)

    env = gym.make("Explorer-v0", **kwargs)
    env.reset(seed=seed, options={"ucav": ucav, "heading": heading, "station": station})
    got = []
    for a0, a1 in actions:
        obs, reward, terminated, truncated, info = env.step(np.array([a0, a1], dtype=np.float64))
        s = env.unwrapped.state
        (x, y, h), (vx, vy, vz) = s["ucav"], s["velocity"]
        got.append(
            dict(
                x=x,
                y=y,
                h=h,
                vx=vx,
                vy=vy,
                vz=vz,
                reward=reward,
                obs=obs,
                terminated=terminated,
                truncated=truncated,
                info=info,
            )
        )
        if terminated or truncated:
            break
    assert len(got) == len(expected)
    for t, (g, e) in enumerate(zip(got, expected)):
        for key in COMPARED:
            assert g[key] == e[key], f"step {t + 1}: {key} {g[key]!r} != {e[key]!r}{STALE}"
        for key in INFO_KEYS:
            assert g["info"][key] == e[key], f"step {t + 1}: info[{key!r}]{STALE}"
        assert tuple(g["info"]["estimate"]) == (e["est_x"], e["est_y"], e["est_h"])
        assert (g["terminated"], g["truncated"]) == (e["terminated"], e["truncated"])
        np.testing.assert_array_equal(
            g["obs"], np.array(e["obs"], dtype=np.float64).astype(np.float32)
        )
    last = expected[-1]
    if "outcome" in last:
        assert got[-1]["info"]["outcome"] == last["outcome"]
        assert got[-1]["info"]["summary"]["mean_accumulated_reward"] == last["mar"]
        assert got[-1]["info"]["summary"]["bha"] == last["episode_bha"]
    if name == "level0-win":
        assert last["terminated"] and last["outcome"] == "win"
