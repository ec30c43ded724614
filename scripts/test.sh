#!/usr/bin/env bash
# Runs every test of tson, installing what is missing first. One release build serves all groups.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup.sh

echo "== cargo test (engine, shaders, CLI; GPU tests on the Vulkan adapter, lavapipe without a GPU)"
cargo test --release --workspace --locked
