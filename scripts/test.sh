#!/usr/bin/env bash
# Runs every test of tson, installing what is missing first. One release build serves all groups.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup.sh

# Every Python test (the package's, the SciPy peer's) runs in one virtual environment.
if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c "import numpy, scipy, pytest, distributed, dask_jobqueue" 2>/dev/null; then
  echo "== setting up .venv for the Python tests"
  python3 -m venv .venv || {
    apt_install "Python virtual environments" python3-venv && python3 -m venv .venv
  }
  .venv/bin/pip install -q --disable-pip-version-check -r tests/peer/requirements.txt
fi

echo "== format, lints and module layering"
rustup component list --installed 2>/dev/null | grep -q '^rustfmt' || rustup component add rustfmt clippy
cargo fmt --all --check
cargo clippy --workspace --all-targets --locked --quiet -- -D warnings
python3 scripts/check_modules.py engine/src src drivers/src viewer/src python/src

echo "== cargo test (engine, shaders, CLI; GPU tests on the Vulkan adapter, lavapipe without a GPU)"
cargo test --release --workspace --locked

# The browser tests drive Debian's Chromium (never a downloaded browser) with playwright-core.
apt_install "the browser tests' headless Chromium" chromium
if [ ! -d tests/browser/node_modules/playwright-core ]; then
  echo "== installing the browser tests' npm packages"
  (cd tests/browser && npm ci --no-audit --no-fund --silent)
fi

echo "== SciPy peer tests (tests/peer)"
cargo build --release --locked --quiet
TSON_BIN="$PWD/target/release/tson" .venv/bin/python -m pytest -q tests/peer

# The package builds against the same target folder and lock file as the rest of the workspace.
echo "== the Python package (python/: pip install ./python, then python/tests)"
.venv/bin/pip install -q --disable-pip-version-check ./python
TSON_BIN="$PWD/target/release/tson" .venv/bin/python -m pytest -q python/tests

echo "== browser tests (tests/browser: headless Chromium)"
(cd tests/browser && TSON_BIN="$PWD/../../target/release/tson" node --test)
