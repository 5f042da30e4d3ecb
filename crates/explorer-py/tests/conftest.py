"""Shared helpers of the explorer_gym tests (run by .ci/run in a fresh virtual env)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

# The repository root (crates/explorer-py/tests/conftest.py → ../../..).
REPO = Path(__file__).resolve().parent.parent.parent.parent


def explorer_binary() -> Path | None:
    """The `explorer` CLI: $EXPLORER_BIN, else target/release/explorer, else on PATH."""
    candidates = [os.environ.get("EXPLORER_BIN"), REPO / "target" / "release" / "explorer"]
    target_dir = os.environ.get("CARGO_TARGET_DIR")
    if target_dir:
        candidates.append(Path(target_dir) / "release" / "explorer")
    for c in candidates:
        if c and Path(c).is_file():
            return Path(c)
    found = shutil.which("explorer")
    return Path(found) if found else None


@pytest.fixture(scope="session")
def explorer_bin() -> Path:
    path = explorer_binary()
    if path is None:
        message = (
            "the explorer binary is missing: run `cargo build --release` at the repository "
            "root first (or set EXPLORER_BIN)"
        )
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return path
