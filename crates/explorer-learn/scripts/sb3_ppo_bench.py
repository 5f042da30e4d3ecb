#!/usr/bin/env python3
"""Stable-Baselines3 PPO throughput on a dummy environment, the shapes of issue 4's
comparison: 8 environments (DummyVecEnv), 256 steps each per rollout, minibatch 256,
10 epochs, one torch thread; policy and value networks either 9 -> 64 -> 64 (SB3's default
MlpPolicy) or Table 2's size, 518 -> 1024 (one hidden layer each).

usage: sb3_ppo_bench.py [--obs-dim 9] [--hidden 64,64] [--rollouts 5]
Prints one JSON object: samples per second of the whole `learn` call, and of collection
and update apart (timed with SB3's callbacks).
"""
import argparse
import json
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv


class Dummy(gym.Env):
    """Random observations, zero reward, 400-step episodes (as explorer's DummyEnv)."""

    def __init__(self, obs_dim):
        self.observation_space = gym.spaces.Box(-1, 1, (obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-1, 1, (2,), np.float32)
        self.t = 0

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.observation_space.sample(), {}

    def step(self, action):
        self.t += 1
        return self.observation_space.sample(), 0.0, False, self.t >= 400, {}


class Timer(BaseCallback):
    def __init__(self):
        super().__init__()
        self.collect = []
        self.t0 = None

    def _on_rollout_start(self):
        self.t0 = time.perf_counter()

    def _on_rollout_end(self):
        self.collect.append(time.perf_counter() - self.t0)

    def _on_step(self):
        return True


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--obs-dim", type=int, default=9)
    p.add_argument("--hidden", default="64,64")
    p.add_argument("--rollouts", type=int, default=5)
    a = p.parse_args()
    torch.set_num_threads(1)
    hidden = [int(h) for h in a.hidden.split(",")]
    env = DummyVecEnv([lambda: Dummy(a.obs_dim) for _ in range(8)])
    model = PPO("MlpPolicy", env, n_steps=256, batch_size=256, n_epochs=10, device="cpu",
                policy_kwargs=dict(net_arch=dict(pi=hidden, vf=hidden)), seed=0)
    model.learn(2048)  # warm-up rollout
    timer = Timer()
    t = time.perf_counter()
    model.learn(2048 * a.rollouts, callback=timer, reset_num_timesteps=False)
    total = time.perf_counter() - t
    n = 2048 * a.rollouts
    collect = sum(timer.collect)
    print(json.dumps({
        "sb3": __import__("stable_baselines3").__version__, "torch": torch.__version__,
        "obs_dim": a.obs_dim, "hidden": hidden, "samples": n,
        "train_steps_per_s": n / total, "collect_steps_per_s": n / collect,
        "update_samples_per_s": n / (total - collect),
    }))


if __name__ == "__main__":
    main()
