"""A training run's TensorBoard event file, read by TensorBoard's own reader (issue 25)."""

import subprocess

import pytest

event_accumulator = pytest.importorskip(
    "tensorboard.backend.event_processing.event_accumulator",
    reason="tensorboard is not installed",
)


def train(explorer_bin, out, episodes, *extra):
    subprocess.run(
        [str(explorer_bin), "train", "--preset", "fast", "--episodes", str(episodes),
         "--checkpoint-every", "20", "--seed", "3", "--out", str(out), *extra],
        check=True,
        capture_output=True,
    )


def scalars(run):
    acc = event_accumulator.EventAccumulator(str(run / "tb"))
    acc.Reload()
    return {tag: acc.Scalars(tag) for tag in acc.Tags()["scalars"]}


def test_a_run_writes_sb3_tags_that_tensorboard_reads(explorer_bin, tmp_path):
    run = tmp_path / "run"
    train(explorer_bin, run, 200)
    s = scalars(run)
    for tag in ["rollout/ep_rew_mean", "rollout/ep_len_mean", "rollout/win_rate",
                "time/fps", "train/critic_loss", "eval/win_rate",
                "train/entropy_loss", "train/approx_kl", "train/clip_fraction"]:
        assert tag in s, (tag, sorted(s))
    # PPO (CLIP) has no adaptive coefficient and no critic of actions: no all-zero
    # `train/alpha` or `train/q_mean` curve.
    assert "train/alpha" not in s and "train/q_mean" not in s
    # The learner's diagnostics start with its first update and are what PPO reports.
    kl, clip = s["train/approx_kl"], s["train/clip_fraction"]
    assert kl[0].step >= s["train/critic_loss"][0].step
    assert all(0.0 <= e.value < 1.0 for e in kl), [e.value for e in kl]
    assert all(0.0 <= e.value <= 1.0 for e in clip)
    assert any(e.value > 0.0 for e in clip)
    rew = s["rollout/ep_rew_mean"]
    assert len(rew) == 20  # one point every 10 episodes
    steps = [e.step for e in rew]
    assert steps == sorted(set(steps)) and steps[0] > 0  # environment steps, increasing
    assert all(abs(e.value) < 1e6 for e in rew)


def test_resume_continues_the_same_curve(explorer_bin, tmp_path):
    whole, split = tmp_path / "whole", tmp_path / "split"
    train(explorer_bin, whole, 60, "--validate-every", "0")
    train(explorer_bin, split, 40, "--validate-every", "0")
    subprocess.run(
        [str(explorer_bin), "train", "--resume", "--episodes", "60", "--out", str(split)],
        check=True, capture_output=True,
    )
    a, b = scalars(whole), scalars(split)
    for tag in ["rollout/ep_rew_mean", "rollout/win_rate"]:
        assert [(e.step, e.value) for e in a[tag]] == [(e.step, e.value) for e in b[tag]], tag


def test_the_option_turns_it_off(explorer_bin, tmp_path):
    run = tmp_path / "off"
    train(explorer_bin, run, 20, "--no-tensorboard")
    assert not (run / "tb").exists()
