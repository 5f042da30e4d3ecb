"""`python -m explorer_gym.ray_experiment` (issue 16): an experiment run as Ray tasks on a local
Ray equals `explorer experiment` run directly, cell for cell, a task that fails once is
retried, a rerun continues, and without Ray the module says how to install it.

The Ray tests need the optional extra (`pip install "./crates/explorer-py[ray]"`); without it
they are skipped with that reason. They start a local Ray of two CPUs in a subprocess.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from explorer_gym import ray_experiment

try:
    import ray  # noqa: F401

    HAS_RAY = True
except ImportError:
    HAS_RAY = False

needs_ray = pytest.mark.skipif(
    not HAS_RAY, reason='ray is not installed (pip install "./crates/explorer-py[ray]")'
)

# A small experiment for the fault test: 2 cells of 12 episodes.
SMALL = ["--levels", "0", "--rewards", "facing", "--algos", "random,ddpg", "--episodes", "12",
         "--train", "8"]


def drive(out: Path, args: list, env: dict | None = None) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "explorer_gym.ray_experiment", "--address", "local",
           "--num-cpus", "2", "--out", str(out), *args]
    full_env = {**os.environ, **(env or {})}
    return subprocess.run(cmd, capture_output=True, text=True, env=full_env, timeout=600)


def direct(explorer_bin: Path, out: Path, args: list) -> None:
    cmd = [str(explorer_bin), "experiment", "--jobs", "2", "--out", str(out), *args]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr


def without_wall(csv: str) -> list:
    """Every column of an episodes.csv but its last (the wall time)."""
    return [line.rsplit(",", 1)[0] for line in csv.splitlines()]


def wr_tr_rows(table: str) -> list:
    """The first table of table3.md without its CT columns (every third after Level)."""
    rows = []
    for line in table.splitlines():
        if not line.startswith("|"):
            if rows:
                break
            continue
        cells = line.strip("|").split("|")
        head, rest = cells[:2], cells[2:]
        rows.append(head + [c for i, c in enumerate(rest) if i % 3 != 2])
    return rows


def assert_same_cells(a: Path, b: Path) -> None:
    cells = sorted(p.name for p in (a / "cells").iterdir())
    assert cells == sorted(p.name for p in (b / "cells").iterdir())
    for c in cells:
        ea = (a / "cells" / c / "episodes.csv").read_text()
        eb = (b / "cells" / c / "episodes.csv").read_text()
        assert without_wall(ea) == without_wall(eb), c
    sa = json.loads((a / "summary.json").read_text())["entries"]
    sb = json.loads((b / "summary.json").read_text())["entries"]
    strip = lambda entries: [{k: v for k, v in e.items() if k != "ct"} for e in entries]  # noqa: E731
    assert strip(sa) == strip(sb)
    assert wr_tr_rows((a / "table3.md").read_text()) == wr_tr_rows((b / "table3.md").read_text())


@needs_ray
def test_quick_on_a_local_ray_equals_explorer_experiment(explorer_bin: Path, tmp_path: Path):
    direct(explorer_bin, tmp_path / "direct", ["--quick"])
    done = drive(tmp_path / "ray", ["--quick"])
    assert done.returncode == 0, done.stderr
    assert "14/14 done" in done.stderr, done.stderr
    assert_same_cells(tmp_path / "direct", tmp_path / "ray")
    # The same command again runs nothing and keeps every file.
    before = (tmp_path / "ray" / "cells" / "facing-l0-sac-s1" / "cell.json").read_text()
    again = drive(tmp_path / "ray", ["--quick"])
    assert again.returncode == 0, again.stderr
    assert "(14 finished), 0 to run" in again.stderr, again.stderr
    assert (tmp_path / "ray" / "cells" / "facing-l0-sac-s1" / "cell.json").read_text() == before


@needs_ray
def test_a_task_that_fails_once_is_retried_and_the_table_is_the_same(
    explorer_bin: Path, tmp_path: Path
):
    direct(explorer_bin, tmp_path / "direct", SMALL)
    marker = tmp_path / "failed-once"
    hook = {ray_experiment.FAIL_ONCE_ENV: f"{marker}:facing-l0-ddpg-s1"}
    done = drive(tmp_path / "ray", SMALL, env=hook)
    assert done.returncode == 0, done.stderr
    assert marker.exists(), "the hook never made the task fail"
    assert_same_cells(tmp_path / "direct", tmp_path / "ray")


@needs_ray
def test_a_cell_that_keeps_failing_is_reported_and_the_others_finish(tmp_path: Path):
    # `--retries 0` and a hook that fails the task once: it fails for good.
    hook = {ray_experiment.FAIL_ONCE_ENV: f"{tmp_path / 'm'}:facing-l0-ddpg-s1"}
    done = drive(tmp_path / "ray", [*SMALL, "--retries", "0"], env=hook)
    assert done.returncode == 1, done.stderr
    assert "cell failed: facing-l0-ddpg-s1" in done.stderr, done.stderr
    assert (tmp_path / "ray" / "cells" / "facing-l0-random-s1" / "cell.json").exists()
    assert "not finished: facing-l0-ddpg-s1" in done.stderr


def test_bad_options_are_refused_with_the_protocols_message(tmp_path: Path):
    done = drive(tmp_path / "x", ["--levels", "0,7"])
    if not HAS_RAY:
        pytest.skip("ray is not installed: the driver stops before reading its options")
    assert done.returncode == 2
    assert "level" in done.stderr, done.stderr


def test_without_ray_the_module_says_how_to_install_it(tmp_path: Path):
    code = (
        "import sys; sys.modules['ray'] = None\n"
        "from explorer_gym import ray_experiment\n"
        f"sys.exit(ray_experiment.main(['--address', 'local', '--out', {str(tmp_path)!r}]))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 2
    assert 'pip install "./crates/explorer-py[ray]"' in done.stderr, done.stderr
