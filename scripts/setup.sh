#!/usr/bin/env bash
# Installs what tson needs on a fresh Debian/Ubuntu machine, skipping whatever is already there.
# Sourced by scripts/demo.sh and scripts/test.sh; safe to run again.
set -euo pipefail

# apt_install WHY PACKAGE...: installs the Debian packages that are missing.
apt_install() {
  local why="$1"; shift
  local need=()
  for p in "$@"; do dpkg -s "$p" >/dev/null 2>&1 || need+=("$p"); done
  if [ ${#need[@]} -gt 0 ]; then
    echo "setup: installing ${need[*]} ($why)"
    local sudo=""; [ "$(id -u)" -ne 0 ] && sudo="sudo"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${need[@]}" >/dev/null
  fi
}

apt_install "Vulkan loader and Mesa's lavapipe software GPU" mesa-vulkan-drivers libvulkan1

if ! command -v cargo >/dev/null 2>&1; then
  if [ -x "$HOME/.cargo/bin/cargo" ]; then
    export PATH="$HOME/.cargo/bin:$PATH"
  else
    echo "setup: cargo not found; install Rust (https://rustup.rs) first" >&2
    exit 1
  fi
fi

# Mesa's device-select layer prints an XDG_RUNTIME_DIR warning per instance; it selects nothing we need.
export NODEVICE_SELECT=1
