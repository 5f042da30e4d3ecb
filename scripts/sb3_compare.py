#!/usr/bin/env python3
"""Stable-Baselines3's PPO, with its default settings, on our own ``Explorer-v0``: the
yardstick of issue 13 ("a PPO that learns at least as well per sample as a standard one").

It trains ``PPO("MlpPolicy", env)`` (8 environments, n_steps 2048, batch 64, 10 epochs,
gamma 0.99, lambda 0.95, lr 3e-4, clip 0.2, tanh 64-64, orthogonal init) for a number of
environment steps and plays its deterministic policy on fresh test games. Beside it, run our
``ppo-clip`` on the same game and compare at equal environment steps (``total_steps`` in the
run's metrics.csv).

    pip install ./crates/explorer-py stable-baselines3
    python3 scripts/sb3_compare.py --obs paper --steps 2700000 --test 1000 --seed 1
    python3 scripts/sb3_compare.py --obs pos,vel,goal,track,time --steps 2700000

Prints one JSON line: the settings, the training curve (win rate of training episodes per
block of environment steps), the test WR/TR and the wall time. Test games are seeded from
``10**6 + seed * 10**4 + j``, disjoint from the training environments' seeds.
"""
import argparse
import json
import time

import gymnasium as gym
import numpy as np

import explorer_gym  # noqa: F401  (registers Explorer-v0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--level", type=int, default=0)
    ap.add_argument("--reward", default="facing")
    ap.add_argument("--bodies", default="reference")
    ap.add_argument("--obs", default="paper")
    ap.add_argument("--decision-interval", type=float, default=None,
                    help="seconds per decision (the action held in between)")
    ap.add_argument("--reward-scale", default="cycle", choices=["cycle", "second"])
    ap.add_argument("--steps", type=int, default=2_700_000, help="environment steps (decisions)")
    ap.add_argument("--envs", type=int, default=8)
    ap.add_argument("--test", type=int, default=1000, help="test games")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=1, help="torch threads")
    args = ap.parse_args()

    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env

    torch.set_num_threads(args.threads)
    kwargs = dict(level=args.level, reward=args.reward, obs=args.obs, bodies=args.bodies)
    if args.decision_interval is not None:
        kwargs.update(decision_interval=args.decision_interval, reward_scale=args.reward_scale)
    venv = make_vec_env("Explorer-v0", n_envs=args.envs, seed=args.seed, env_kwargs=kwargs)

    class Outcomes(BaseCallback):
        """Win rate of the training episodes per block of 100k environment steps."""

        def __init__(self):
            super().__init__()
            self.blocks = {}

        def _on_step(self):
            for info, done in zip(self.locals["infos"], self.locals["dones"]):
                if done and "outcome" in info:
                    b = self.num_timesteps // 100_000
                    w, n = self.blocks.get(b, (0, 0))
                    self.blocks[b] = (w + (info["outcome"] == "win"), n + 1)
            return True

    cb = Outcomes()
    model = PPO("MlpPolicy", venv, seed=args.seed, verbose=0)
    t0 = time.time()
    model.learn(total_timesteps=args.steps, callback=cb)
    train_s = time.time() - t0

    env = gym.make("Explorer-v0", **kwargs)
    outcomes = []
    steps = []
    for j in range(args.test):
        obs, info = env.reset(seed=10**6 + args.seed * 10**4 + j)
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, r, term, trunc, info = env.step(action)
            done = term or trunc
        outcomes.append(info["outcome"])
        steps.append(info["summary"]["steps"])
    out = dict(
        settings=vars(args),
        curve={str(b * 100_000): round(w / n, 4) for b, (w, n) in sorted(cb.blocks.items())},
        test_wr=outcomes.count("win") / len(outcomes),
        test_tr=outcomes.count("track") / len(outcomes),
        test_mean_steps=float(np.mean(steps)),
        train_s=round(train_s, 1),
        steps_per_s=round(args.steps / train_s, 1),
    )
    print(json.dumps(out))


if __name__ == "__main__":
    main()
