"""Run an ``explorer experiment`` on a Ray cluster: one Ray task per cell.

Usage (the spec options are those of ``explorer experiment``)::

    # every core of this machine
    python -m explorer_gym.ray_experiment --address local --out runs/paper --levels 0,1
    # an existing cluster (`ray start --head` on one machine, `ray start --address HEAD:6379`
    # on the others)
    python -m explorer_gym.ray_experiment --address auto --out runs/paper

What runs where:

- The **driver** (this module, on the machine you start it on) creates or opens the
  experiment folder ``--out`` (``experiment.json``, ``plan.txt``), submits one task per cell
  that is not finished, writes each finished cell's files into ``--out/cells/KEY/`` (atomically,
  ``cell.json`` last), shows progress, and writes the report (``table3.md``, figures) at the end.
- A **task** runs one cell through the Python bindings (``explorer_gym._explorer.run_cell``)
  in a temporary folder of its own node and returns the cell's files, so no shared
  filesystem is needed. With ``--shared`` the tasks write into ``--out`` directly (it must be
  the same path on every node), and a cell left half-done resumes from its checkpoint.

A cell is deterministic (its episode stream and its learner's generators come from the
seed), so a task that fails or loses its node is simply run again (``--retries``); a cell that
keeps failing is reported with its error and the other cells go on. Ctrl-C leaves every
finished cell on disk, and the same command continues the experiment.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Optional

from . import _explorer

#: Test hook: ``PATH:KEY`` makes the task of cell KEY fail once (it creates PATH when it does),
#: so the fault test can check that the driver retries it.
FAIL_ONCE_ENV = "EXPLORER_TEST_FAIL_ONCE"

_SPEC_OPTIONS = [
    # (flag, ExperimentOptions field, type)
    ("--levels", "levels", str),
    ("--rewards", "rewards", str),
    ("--algos", "algos", str),
    ("--episodes", "episodes", int),
    ("--train", "train", int),
    ("--recipe", "recipe", str),
    ("--preset", "preset", str),
    ("--obs", "obs", str),
    ("--search-bonus", "search_bonus", float),
    ("--win-bonus", "win_bonus", float),
    ("--decision-interval", "decision_interval", str),
    ("--reward-scale", "reward_scale", str),
    ("--actions", "actions", str),
    ("--validate-every", "validate_every", int),
    ("--validation-games", "validation_games", int),
    ("--bodies", "bodies", str),
    ("--collision", "collision", str),
    ("--seeds", "seeds", str),
    ("--train-minutes", "train_minutes", float),
    ("--train-steps", "train_steps", int),
]


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m explorer_gym.ray_experiment",
        description="Run the cells of an `explorer experiment` as Ray tasks.",
    )
    p.add_argument(
        "--address",
        required=True,
        help="`local` (start Ray on this machine, all its cores), `auto` (the cluster this "
        "machine belongs to) or HOST:PORT of a cluster's head",
    )
    p.add_argument("--out", required=True, type=Path, help="the experiment folder")
    for flag, field, kind in _SPEC_OPTIONS:
        p.add_argument(flag, dest=field, type=kind, default=None)
    p.add_argument(
        "--set",
        dest="settings",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="replace a learner setting in every learner's preset (repeatable)",
    )
    p.add_argument("--quick", action="store_true", help="the tiny pipeline of `--quick`")
    p.add_argument(
        "--shared",
        action="store_true",
        help="--out is the same path on every node: tasks write into it directly",
    )
    p.add_argument(
        "--retries",
        type=int,
        default=2,
        help="times a failed task is run again (default 2)",
    )
    p.add_argument(
        "--num-cpus",
        type=int,
        default=None,
        help="with --address local: the CPUs Ray may use (default: all)",
    )
    return p


def experiment_options(args: argparse.Namespace) -> dict:
    """The ``ExperimentOptions`` of the command line (options left out are not sent)."""
    out: dict = {}
    for _, field, _ in _SPEC_OPTIONS:
        value = getattr(args, field)
        if value is not None:
            out[field] = value
    if args.settings:
        out["settings"] = list(args.settings)
    if args.quick:
        out["quick"] = True
    return out


def _maybe_fail(key: str) -> None:
    """The fault test's hook (see :data:`FAIL_ONCE_ENV`)."""
    hook = os.environ.get(FAIL_ONCE_ENV)
    if not hook:
        return
    marker, _, target = hook.rpartition(":")
    if target == key and not os.path.exists(marker):
        Path(marker).write_text("failed once\n")
        raise RuntimeError(f"{FAIL_ONCE_ENV}: the task of {key} fails once, as asked")


def run_cell_task(spec_text: str, key: str, shared_out: Optional[str]) -> dict:
    """The body of a cell's task: runs the cell and returns its files ``{relative path:
    bytes}`` (nothing with a shared folder, where it wrote them itself)."""
    _maybe_fail(key)
    if shared_out is not None:
        _explorer.run_cell(shared_out, key)
        return {}
    tmp = tempfile.mkdtemp(prefix="explorer-cell-")
    try:
        Path(tmp, "experiment.json").write_text(spec_text)
        _explorer.run_cell(tmp, key)
        cell = Path(tmp, "cells", key)
        return {
            str(p.relative_to(cell)): p.read_bytes()
            for p in sorted(cell.rglob("*"))
            if p.is_file() and not p.name.endswith(".tmp")
        }
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _write_atomic(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def store_cell(out: Path, key: str, files: dict) -> None:
    """Writes a finished cell's files into ``out/cells/key``, ``cell.json`` last (so a cell
    with it is complete)."""
    cell = out / "cells" / key
    for rel in sorted(files, key=lambda r: r == "cell.json"):
        _write_atomic(cell / rel, files[rel])


def _eta(done: int, total: int, started: float) -> str:
    if done == 0:
        return "?"
    left = (time.monotonic() - started) / done * (total - done)
    return f"{int(left // 60)}m{int(left % 60):02d}s"


def main(argv: Optional[list] = None) -> int:
    args = parser().parse_args(argv)
    try:
        import ray
    except ImportError:
        print(
            "explorer_gym.ray_experiment needs Ray: pip install \"./crates/explorer-py[ray]\" "
            "(or pip install 'ray>=2.9')",
            file=sys.stderr,
        )
        return 2
    out = args.out.resolve()
    try:
        keys = _explorer.prepare_experiment(str(out), json.dumps(experiment_options(args)))
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    todo = [k for k in keys if _explorer.cell_status(str(out), k) != "finished"]
    spec_text = (out / "experiment.json").read_text()
    env_vars = {FAIL_ONCE_ENV: os.environ[FAIL_ONCE_ENV]} if FAIL_ONCE_ENV in os.environ else {}
    init: dict = {"runtime_env": {"env_vars": env_vars}, "log_to_driver": False}
    if args.address == "local":
        init["num_cpus"] = args.num_cpus
        init["include_dashboard"] = False
    else:
        init["address"] = args.address
    ray.init(**init)
    task = ray.remote(run_cell_task).options(
        num_cpus=1, max_retries=args.retries, retry_exceptions=True
    )
    shared = str(out) if args.shared else None
    print(
        f"experiment {out}: {len(keys)} cells ({len(keys) - len(todo)} finished), "
        f"{len(todo)} to run on {int(ray.cluster_resources().get('CPU', 0))} CPUs",
        file=sys.stderr,
    )
    pending = {task.remote(spec_text, key, shared): key for key in todo}
    failures: dict = {}
    done = 0
    started = time.monotonic()
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=5.0)
            for ref in ready:
                key = pending.pop(ref)
                try:
                    store_cell(out, key, ray.get(ref))
                    done += 1
                except Exception as e:  # a task that failed every retry
                    failures[key] = str(e).strip().splitlines()[-1] if str(e).strip() else repr(e)
            print(
                f"cells: {done}/{len(todo)} done, {len(pending)} running or queued, "
                f"{len(failures)} failed, ETA {_eta(done, len(todo), started)}",
                file=sys.stderr,
            )
    except KeyboardInterrupt:
        for ref in pending:
            ray.cancel(ref, force=True)
        print(
            f"interrupted: {done} cells finished in this session are on disk; run the same "
            "command again to continue",
            file=sys.stderr,
        )
        return 130
    finally:
        ray.shutdown()
    files, unfinished = _explorer.write_report(str(out))
    for f in files:
        print(f)
    for key, error in failures.items():
        print(f"cell failed: {key}: {error}", file=sys.stderr)
    if unfinished:
        print(f"not finished: {', '.join(unfinished)}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
