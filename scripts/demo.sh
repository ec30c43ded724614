#!/usr/bin/env bash
# The main job of tson on a fresh machine: installs what is missing, builds, and runs `tson demo`
# (simulate a sample under the paper's 69 captures, fit every texel on the GPU, write the maps).
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup.sh

cargo build --release --locked --quiet
target/release/tson --verbose demo --out "${TSON_DEMO_OUT:-out/demo}" "$@"
