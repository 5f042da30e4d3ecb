"""Steps per second of Explorer from Python (the numbers in docs/PERFORMANCE.md).

    python crates/explorer-py/bench.py [--seconds 5] [--num-envs 64]

Measures, on level 0 with the `paper` observation:
- `gymnasium.utils.performance.benchmark_step` on `gym.make("Explorer-v0")` (a Python loop
  with random actions through Gymnasium's default wrappers), beside the same function on
  CartPole-v1 and Pendulum-v1 as a yardstick;
- a Python loop with a fixed action, through the wrappers of `gym.make` and on the
  unwrapped env (`benchmark_step` spends most of its time in `action_space.sample()`);
- `explorer_gym.VectorEnv(num_envs)` with 1 and 2 threads (environment steps per second,
  random actions drawn once per batch by numpy), and Gymnasium's `SyncVectorEnv` over the
  same number of single environments for comparison.
Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import explorer_gym
import gymnasium as gym
import numpy as np
from explorer_gym import VectorEnv
from gymnasium.utils.performance import benchmark_step


def bare_loop(seconds: float, unwrapped: bool) -> float:
    env = gym.make("Explorer-v0")
    if unwrapped:
        env = env.unwrapped
    env.reset(seed=0)
    action = np.array([0.3, 0.1], np.float32)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        _, _, terminated, truncated, _ = env.step(action)
        steps += 1
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def vector(envs, seconds: float) -> float:
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    n = envs.num_envs
    batches, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        envs.step(rng.uniform(-1, 1, (n, 2)).astype(np.float32))
        batches += 1
    return batches * n / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="duration of each measurement")
    parser.add_argument("--num-envs", type=int, default=64, help="environments in the batch")
    args = parser.parse_args()
    s, n = args.seconds, args.num_envs

    rows = [
        ("CartPole-v1, benchmark_step", benchmark_step(gym.make("CartPole-v1"), s, seed=0)),
        ("Pendulum-v1, benchmark_step", benchmark_step(gym.make("Pendulum-v1"), s, seed=0)),
        ("Explorer-v0, benchmark_step", benchmark_step(gym.make("Explorer-v0"), s, seed=0)),
        ("Explorer-v0, Python loop, fixed action", bare_loop(s, unwrapped=False)),
        ("Explorer-v0 unwrapped, Python loop, fixed action", bare_loop(s, unwrapped=True)),
        (f"explorer_gym.VectorEnv({n}, threads=1)", vector(VectorEnv(n, threads=1), s)),
        (f"explorer_gym.VectorEnv({n}, threads=2)", vector(VectorEnv(n, threads=2), s)),
        (
            f"SyncVectorEnv of {n} Explorer-v0 (same-step)",
            vector(
                gym.vector.SyncVectorEnv(
                    [lambda: gym.make("Explorer-v0") for _ in range(n)],
                    autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
                ),
                s,
            ),
        ),
    ]
    print(
        f"explorer_gym {explorer_gym.__version__}, gymnasium {gym.__version__}, numpy "
        f"{np.__version__}, Python {platform.python_version()}, {os.cpu_count()} CPUs, "
        f"{s:g} s per row"
    )
    print()
    print("| environment | steps/s |")
    print("|---|---:|")
    for name, rate in rows:
        print(f"| {name} | {rate:,.0f} |")


if __name__ == "__main__":
    main()
