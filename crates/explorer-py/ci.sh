#!/usr/bin/env bash
# The Python part of CI (called from .ci/run): build and install explorer_gym into a fresh
# virtual environment with one `pip install`, exactly as the README tells a user, and run
# its pytest suite. Needs python3 (>= 3.9) with venv, a Rust toolchain, and PyPI.
set -euo pipefail
cd "$(dirname "$0")/../.."
start=$SECONDS

# The rollout-parity test runs the `explorer` binary. In CI the Rust tests above have just
# built it (`cargo test --release` builds the binary for its integration tests); building it
# again could recompile the learning crates with other features, so it is reused.
bin="${CARGO_TARGET_DIR:-$PWD/target}/release/explorer"
if [[ -n "${CI:-}" && -x "$bin" ]]; then
    echo "== python: using $bin from the Rust tests"
else
    echo "== python: explorer binary for the rollout-parity test"
    cargo build --release --bin explorer
fi

venv="$(mktemp -d)/venv"
echo "== python: fresh venv at $venv"
python3 -m venv "$venv"
export PIP_DISABLE_PIP_VERSION_CHECK=1
"$venv/bin/python" -m pip install --quiet --upgrade pip

echo "== python: pip install ./crates/explorer-py pytest"
"$venv/bin/python" -m pip install --quiet ./crates/explorer-py pytest

# The Ray experiment driver's tests need the optional extra; they are skipped (with the
# reason) if Ray does not install here.
echo "== python: pip install ./crates/explorer-py[ray] (optional, for the Ray tests)"
"$venv/bin/python" -m pip install --quiet "./crates/explorer-py[ray]" \
    || echo "ray did not install; the Ray experiment tests will be skipped"

# RecordVideo needs moviepy; its test is skipped (with the reason) if it does not install
# or if this build has no renderer.
if "$venv/bin/python" -c 'import explorer_gym, sys; sys.exit(0 if explorer_gym.HAS_RENDERER else 1)'; then
    echo "== python: moviepy (optional, for the RecordVideo test)"
    "$venv/bin/python" -m pip install --quiet moviepy \
        || echo "moviepy did not install; the RecordVideo test will be skipped"
fi

# The TensorBoard test reads a run's event file with TensorBoard's own reader.
echo "== python: tensorboard (for the event-file test)"
"$venv/bin/python" -m pip install --quiet tensorboard \
    || echo "tensorboard did not install; the event-file test will be skipped"

echo "== python: pytest"
EXPLORER_BIN="$bin" "$venv/bin/python" -m pytest -q -p no:cacheprovider \
    crates/explorer-py/tests
echo "== python: done in $((SECONDS - start)) s"
