#!/usr/bin/env bash
# Idempotent setup: system packages, a venv in .venv, pinned Python deps, the package itself.
set -euo pipefail
cd "$(dirname "$0")/.."

need_apt=()
# gcc + libc6-dev build the controller's native kernels on first use (policies/native)
for pkg in libusb-1.0-0 libgomp1 gcc libc6-dev; do
    dpkg -s "$pkg" >/dev/null 2>&1 || need_apt+=("$pkg")
done
# a headless Chromium shows the leaderboard page as a browser does (tests/test_leaderboard_page.py drives it)
dpkg -s chromium-headless-shell >/dev/null 2>&1 || need_apt+=(chromium-headless-shell)
if [ ${#need_apt[@]} -gt 0 ]; then
    SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need_apt[@]}"
fi

# A render device for SAPIEN (cameras, shaded images): Mesa's lavapipe Vulkan driver, 24.3 or newer (SAPIEN
# needs VK_KHR_external_semaphore_fd). Debian 12's own Mesa is too old; its backports have a new one.
bash scripts/render-device.sh || true

PYTHON="${PYTHON:-python3}"
[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
# torch first, pinned: a plain "torch" requirement would pull a multi-GB CUDA build
.venv/bin/python -m pip install -q --disable-pip-version-check "torch==2.13.0"
.venv/bin/python -m pip install -q --disable-pip-version-check -e ".[dev,ray]"
# the worked example of a third-party agent (tests/example_agent): registered through an entry point only
.venv/bin/python -m pip install -q --disable-pip-version-check --no-deps ./tests/example_agent
