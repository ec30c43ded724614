#!/usr/bin/env bash
# Runs every test of tson, installing what is missing first. One release build serves all groups.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup.sh

# The SciPy peer tests run in a virtual environment of their own.
if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c "import numpy, scipy, pytest" 2>/dev/null; then
  echo "== setting up .venv for the SciPy peer tests"
  python3 -m venv .venv || {
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv >/dev/null && python3 -m venv .venv
  }
  .venv/bin/pip install -q --disable-pip-version-check -r tests/peer/requirements.txt
fi

echo "== cargo test (engine, shaders, CLI; GPU tests on the Vulkan adapter, lavapipe without a GPU)"
cargo test --release --workspace --locked

echo "== SciPy peer tests (tests/peer)"
cargo build --release --locked --quiet
TSON_BIN="$PWD/target/release/tson" .venv/bin/python -m pytest -q tests/peer
