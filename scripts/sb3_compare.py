#!/usr/bin/env python3
"""Each of our learners beside its Stable-Baselines3 twin, at equal environment steps, on the
same test games: the yardstick of issue 22 ("learners as good as the standard
implementations").

For every seed it trains SB3's learner with its default settings on our ``Explorer-v0``
(``PPO``: 8 environments, n_steps 2048, batch 64, 10 epochs, tanh 64-64; ``A2C``, ``SAC``,
``DDPG``, ``TD3``: one environment, SB3's defaults) for ``--steps`` environment steps, and
with ``--ours`` also trains our twin with ``explorer train --recipe paper --algo ALGO
--max-steps STEPS`` (the paper's protocol: every cycle, the ``paper`` observation, world
actions, no bonus). Both frozen, deterministic policies then play the same test games: the
games of ``explorer eval --seed TEST_SEED`` (the same game seeds, computed here as
``explorer eval --episodes-csv`` lists them), so the two columns differ only by the learner.

    pip install ./crates/explorer-py stable-baselines3
    python3 scripts/sb3_compare.py --algo ppo --obs paper --steps 2700000 --seeds 1,2,3 --ours
    python3 scripts/sb3_compare.py --algo a2c --steps 1000000 --seeds 1,2,3 --ours
    python3 scripts/sb3_compare.py --algo ppo --sb3-only --seed 1   # SB3 alone, as before

Prints one JSON line per run (``side`` = ``sb3`` or ``ours``): the settings, the training
curve (win rate of training episodes per block of 100k steps), the test WR/TR, mean steps and
the wall time; then a table of the means. Runs one after another on one thread each; SB3's
SAC and DDPG make about 30 steps/s on one core, so give them days: ``--save DIR`` keeps each
finished SB3 run's JSON there (a rerun skips the runs already saved), and with it an SB3 run
is checkpointed into ``DIR`` every ``--checkpoint-every`` steps (the model, its replay buffer,
the training curve so far), so a killed or ``--max-minutes``-stopped run continues from its
last checkpoint when the same command is run again. A resumed SB3 run is not bit for bit the
uninterrupted one (the environments' episodes in flight are not saved: they start afresh).

    python3 scripts/sb3_compare.py --algo sac --steps 1000000 --seed 1 --save sb3runs \
        --max-minutes 600        # again and again, until the run's JSON is in sb3runs

With ``--tensorboard DIR`` SB3 writes its TensorBoard events (its own tags, and
``rollout/win_rate``) to ``DIR/<run tag>_1``: ``tensorboard --logdir`` shows them beside our run
folders, and ``explorer plot RUN... DIR/<run tag>_1 --out FILE.png`` draws them in one picture.
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

# Our learner beside each SB3 one (A2C is the synchronous form of A3C's loss; PPO (KL) has no
# SB3 twin and is set beside SB3's PPO).
OURS = {"ppo": "ppo-clip", "ppo-kl": "ppo-kl", "a2c": "a3c", "sac": "sac", "ddpg": "ddpg",
        "td3": "td3"}


def game_kwargs(args):
    kwargs = dict(level=args.level, reward=args.reward, obs=args.obs, bodies=args.bodies)
    if args.decision_interval is not None:
        kwargs.update(decision_interval=args.decision_interval, reward_scale=args.reward_scale)
    return kwargs


def derive_seed(seed, index):
    """``explorer_learn::common::derive_seed`` (SplitMix64 of ``seed`` and ``index``)."""
    m = 2**64 - 1
    z = seed ^ (((index + 1) * 0x9E3779B97F4A7C15) & m)
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & m
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & m
    return z ^ (z >> 31)


def test_seeds(args):
    """The game seeds of ``explorer eval --seed TEST_SEED``'s first ``--test`` games
    (``explorer_learn::training::eval::eval_game_seed``; ``explorer eval --episodes-csv`` lists them)."""
    salt = 0x5EED_E7A1_0000_0001
    return [derive_seed(args.test_seed ^ salt, j) for j in range(args.test)]


class Stopped(Exception):
    """The SB3 run reached --max-minutes; its checkpoint is saved."""


def sb3_run(args, seed, seeds, ckpt=None, tb_name="sb3"):
    """Trains and tests SB3's learner; with ``ckpt`` (a path prefix) checkpoints and resumes;
    with --tensorboard its event files go to ``TENSORBOARD/<tb_name>_1``."""
    import gymnasium as gym
    import torch
    import stable_baselines3 as sb3
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env

    import explorer_gym  # noqa: F401  (registers Explorer-v0)

    torch.set_num_threads(args.threads)
    kwargs = game_kwargs(args)
    learner = {"ppo": sb3.PPO, "ppo-kl": sb3.PPO, "a2c": sb3.A2C, "sac": sb3.SAC,
               "ddpg": sb3.DDPG, "td3": sb3.TD3}[args.algo]
    envs = args.envs if args.envs is not None else (8 if args.algo.startswith("ppo") else 1)
    venv = make_vec_env("Explorer-v0", n_envs=envs, seed=seed, env_kwargs=kwargs)

    class Outcomes(BaseCallback):
        """Win rate of the training episodes per block of 100k environment steps, and (with
        --tensorboard) ``rollout/win_rate``, the win rate of the last 100 training episodes,
        logged beside SB3's ``rollout/ep_rew_mean`` as ``explorer train`` logs it."""

        def __init__(self):
            super().__init__()
            self.blocks = {}
            self.recent = []

        def _on_step(self):
            for info, done in zip(self.locals["infos"], self.locals["dones"]):
                if done and "outcome" in info:
                    b = self.num_timesteps // 100_000
                    w, n = self.blocks.get(b, (0, 0))
                    self.blocks[b] = (w + (info["outcome"] == "win"), n + 1)
                    self.recent = (self.recent + [info["outcome"] == "win"])[-100:]
            return True

        def _on_rollout_end(self):
            if self.recent:
                self.logger.record("rollout/win_rate", float(np.mean(self.recent)))

    class Checkpoints(BaseCallback):
        """Saves the model, its replay buffer and the curve every --checkpoint-every steps
        (atomically: written beside, then renamed), and stops at --max-minutes."""

        def __init__(self, outcomes, start, earlier_s):
            super().__init__()
            self.outcomes, self.start, self.earlier_s = outcomes, start, earlier_s
            self.last = None

        def save(self):
            self.model.save(ckpt + ".model.tmp.zip")
            if hasattr(self.model, "replay_buffer"):
                self.model.save_replay_buffer(ckpt + ".buffer.tmp.pkl")
                os.replace(ckpt + ".buffer.tmp.pkl", ckpt + ".buffer.pkl")
            os.replace(ckpt + ".model.tmp.zip", ckpt + ".model.zip")
            state = dict(steps=self.num_timesteps, blocks=self.outcomes.blocks,
                         train_s=self.earlier_s + time.time() - self.start)
            with open(ckpt + ".state.tmp", "w") as f:
                json.dump({**state, "blocks": {str(k): v for k, v in state["blocks"].items()}}, f)
            os.replace(ckpt + ".state.tmp", ckpt + ".state.json")

        def _on_step(self):
            if self.last is None:
                self.last = self.num_timesteps
            if self.num_timesteps - self.last >= args.checkpoint_every:
                self.save()
                self.last = self.num_timesteps
            if args.max_minutes and time.time() - self.start > 60 * args.max_minutes:
                self.save()
                raise Stopped()
            return True

    cb = Outcomes()
    earlier_s, done_steps = 0.0, 0
    if ckpt and os.path.exists(ckpt + ".state.json"):
        with open(ckpt + ".state.json") as f:
            state = json.load(f)
        model = learner.load(ckpt + ".model.zip", env=venv)
        if os.path.exists(ckpt + ".buffer.pkl"):
            model.load_replay_buffer(ckpt + ".buffer.pkl")
        cb.blocks = {int(k): tuple(v) for k, v in state["blocks"].items()}
        earlier_s, done_steps = state["train_s"], state["steps"]
        print(f"resuming {ckpt} at step {done_steps}", file=sys.stderr)
    else:
        model = learner("MlpPolicy", venv, seed=seed, verbose=0,
                        tensorboard_log=args.tensorboard)
    t0 = time.time()
    callbacks = [cb]
    if ckpt:
        callbacks.append(Checkpoints(cb, t0, earlier_s))
    model.learn(total_timesteps=max(args.steps - done_steps, 0), callback=callbacks,
                reset_num_timesteps=done_steps == 0, tb_log_name=tb_name)
    train_s = earlier_s + time.time() - t0
    env = gym.make("Explorer-v0", **kwargs)
    outcomes, steps = [], []
    for game_seed in seeds:
        obs, info = env.reset(seed=game_seed)
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, r, term, trunc, info = env.step(action)
            done = term or trunc
        outcomes.append(info["outcome"])
        steps.append(info["summary"]["steps"])
    curve = {str(b * 100_000): round(w / n, 4) for b, (w, n) in sorted(cb.blocks.items())}
    return dict(side="sb3", learner=learner.__name__, seed=seed, curve=curve,
                test_wr=outcomes.count("win") / len(outcomes),
                test_tr=outcomes.count("track") / len(outcomes),
                test_mean_steps=float(np.mean(steps)), train_s=round(train_s, 1),
                steps_per_s=round(args.steps / train_s, 1))


def ours_run(args, seed, work):
    run = os.path.join(work, f"ours-{args.algo}-s{seed}")
    cmd = [args.explorer, "train", "--recipe", "paper", "--algo", OURS[args.algo], "--level",
           str(args.level), "--reward", args.reward, "--bodies", args.bodies, "--obs", args.obs,
           "--seed", str(seed), "--episodes", "100000000", "--max-steps", str(args.steps),
           "--out", run, "--overwrite"]
    if args.algo == "a2c":
        cmd += ["--workers", "1"]
    cmd += args.ours_args.split()
    t0 = time.time()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    train_s = time.time() - t0
    out = subprocess.run(
        [args.explorer, "eval", "--run", run, "--episodes", str(args.test), "--seed",
         str(args.test_seed), "--json"],
        check=True, capture_output=True, text=True).stdout
    r = json.loads(out)
    blocks, total = {}, 0
    with open(os.path.join(run, "metrics.csv")) as f:
        for row in csv.DictReader(f):
            total = int(row["total_steps"])
            b = (total - int(row["steps"])) // 100_000
            w, n = blocks.get(b, (0, 0))
            blocks[b] = (w + (row["outcome"] == "win"), n + 1)
    curve = {str(b * 100_000): round(w / n, 4) for b, (w, n) in sorted(blocks.items())}
    return dict(side="ours", learner=OURS[args.algo], seed=seed, curve=curve,
                test_wr=r["wr"], test_tr=r["tr"], test_mean_steps=r["mean_steps"],
                train_s=round(train_s, 1), steps=total, run=run,
                extra_args=args.ours_args)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--algo", default="ppo", choices=sorted(OURS))
    ap.add_argument("--level", type=int, default=0)
    ap.add_argument("--reward", default="facing")
    ap.add_argument("--bodies", default="reference")
    ap.add_argument("--obs", default="paper")
    ap.add_argument("--decision-interval", type=float, default=None,
                    help="seconds per decision (SB3 side; the action held in between)")
    ap.add_argument("--reward-scale", default="cycle", choices=["cycle", "second"])
    ap.add_argument("--steps", type=int, default=2_700_000, help="environment steps (decisions)")
    ap.add_argument("--envs", type=int, default=None,
                    help="SB3's environments (default: 8 for PPO, 1 for the others)")
    ap.add_argument("--test", type=int, default=1000, help="test games")
    ap.add_argument("--test-seed", type=int, default=1,
                    help="seed of the test games (explorer eval --seed; default 1, eval's own)")
    ap.add_argument("--seed", type=int, default=None, help="one seed (or --seeds)")
    ap.add_argument("--seeds", default="1", help="comma-separated seeds")
    ap.add_argument("--threads", type=int, default=1, help="torch threads")
    ap.add_argument("--ours", action="store_true", help="also train and test our twin")
    ap.add_argument("--sb3-only", action="store_true", help="(the default without --ours)")
    ap.add_argument("--ours-only", action="store_true", help="our twin alone")
    ap.add_argument("--ours-args", default="", help="extra options for explorer train")
    ap.add_argument("--explorer", default=os.path.join("target", "release", "explorer"),
                    help="the explorer binary")
    ap.add_argument("--save", default=None, help="folder for each run's JSON (reruns skip)")
    ap.add_argument("--tensorboard", default=None,
                    help="SB3's tensorboard_log: event files in DIR/<run tag>_1, with "
                         "rollout/win_rate beside SB3's own tags (explorer plot reads them)")
    ap.add_argument("--work", default=None, help="folder for our run folders (default: temp)")
    ap.add_argument("--checkpoint-every", type=int, default=50_000,
                    help="with --save: checkpoint an SB3 run every this many steps")
    ap.add_argument("--max-minutes", type=float, default=None,
                    help="with --save: stop an SB3 run (checkpointed) after this many minutes")
    args = ap.parse_args()
    seeds = [args.seed] if args.seed is not None else [int(s) for s in args.seeds.split(",")]
    games = test_seeds(args)
    work = args.work or tempfile.mkdtemp(prefix="sb3-compare-")
    rows = []
    sides = (["ours"] if args.ours_only else ["sb3"] + (["ours"] if args.ours else []))
    for seed in seeds:
        for side in sides:
            tag = f"{side}-{args.algo}-{args.obs}-L{args.level}-{args.steps}-s{seed}"
            saved = os.path.join(args.save, tag + ".json") if args.save else None
            if saved and os.path.exists(saved):
                with open(saved) as f:
                    row = json.load(f)
            else:
                if side == "sb3":
                    ckpt = os.path.join(args.save, tag) if args.save else None
                    if ckpt:
                        os.makedirs(args.save, exist_ok=True)
                    try:
                        row = sb3_run(args, seed, games, ckpt, tb_name=tag)
                    except Stopped:
                        print(f"{tag}: stopped at --max-minutes, checkpointed in {args.save}; "
                              "run the same command again to continue", file=sys.stderr)
                        return
                else:
                    row = ours_run(args, seed, work)
                row["settings"] = vars(args)
                if saved:
                    os.makedirs(args.save, exist_ok=True)
                    with open(saved + ".tmp", "w") as f:
                        json.dump(row, f)
                    os.replace(saved + ".tmp", saved)
            print(json.dumps(row), flush=True)
            rows.append(row)
    for side in sides:
        got = [r for r in rows if r["side"] == side]
        wr = [100 * r["test_wr"] for r in got]
        secs = [r["train_s"] for r in got]
        print(f"{side:5} {got[0]['learner']:10} WR % " + " / ".join(f"{w:.1f}" for w in wr)
              + f"  mean {np.mean(wr):.1f}  train s {np.mean(secs):.0f}", file=sys.stderr)


if __name__ == "__main__":
    main()
