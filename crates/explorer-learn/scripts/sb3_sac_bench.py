#!/usr/bin/env python3
"""Stable-Baselines3's SAC updates per second at our benchmark's shapes: the yardstick of
`explorer bench-learn --algo sac` (docs/PERFORMANCE.md).

A dummy Box environment of `--obs-dim` observations and 2 actions; the replay buffer is
filled with random transitions, then `--updates` gradient steps of batch `--batch` are timed
(after 5 warm-up steps) with `torch.set_num_threads(--threads)`. Prints one JSON line.

    pip install stable-baselines3
    python crates/explorer-learn/scripts/sb3_sac_bench.py --obs-dim 518 --hidden 1024 --updates 50
    python crates/explorer-learn/scripts/sb3_sac_bench.py --obs-dim 9 --hidden 64,64 --updates 1000
"""
import argparse
import json
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import SAC


class Dummy(gym.Env):
    def __init__(self, obs_dim):
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, seed=None, options=None):
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.5, False, False, {}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--obs-dim", type=int, default=518)
    ap.add_argument("--hidden", default="1024")
    ap.add_argument("--batch", type=int, default=128)
    ap.add_argument("--updates", type=int, default=50)
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    hidden = [int(h) for h in a.hidden.split(",")]
    model = SAC("MlpPolicy", Dummy(a.obs_dim), batch_size=a.batch, buffer_size=10_000,
                policy_kwargs={"net_arch": hidden}, device="cpu", seed=0)
    rng = np.random.default_rng(0)
    for _ in range(4 * a.batch):
        o = rng.uniform(-1, 1, (1, a.obs_dim)).astype(np.float32)
        n = rng.uniform(-1, 1, (1, a.obs_dim)).astype(np.float32)
        act = rng.uniform(-1, 1, (1, 2)).astype(np.float32)
        model.replay_buffer.add(o, n, act, np.array([0.5]), np.array([False]), [{}])
    model._setup_learn(total_timesteps=1)  # the logger and the schedules train() needs
    model.train(gradient_steps=5, batch_size=a.batch)
    t = time.perf_counter()
    model.train(gradient_steps=a.updates, batch_size=a.batch)
    s = time.perf_counter() - t
    print(json.dumps({"obs_dim": a.obs_dim, "hidden": hidden, "batch": a.batch,
                      "threads": a.threads, "updates_per_s": a.updates / s,
                      "torch": torch.__version__}))


if __name__ == "__main__":
    main()
