#!/usr/bin/env bash
# Idempotent set-up of a fresh machine: a virtual environment with the ROS 2
# Jazzy wheels and the pinned dependencies, then a colcon build of this
# package into ./install.  A second run reinstalls nothing.
# Source it (. scripts/setup.sh) to get the environment in your shell.
set -eo pipefail
ROOT="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")/.." && pwd)"
VENV="${FRACDAMP_VENV:-$ROOT/.venv}"
PY="${PYTHON:-python3}"
if [ ! -x "$VENV/bin/python" ]; then
  echo "[setup] creating $VENV"
  "$PY" -m venv "$VENV"
fi
if ! cmp -s "$ROOT/requirements.txt" "$VENV/.fracdamp-requirements"; then
  echo "[setup] installing requirements (ROS 2 Jazzy wheels, numpy, scipy, mcap, colcon)"
  "$VENV/bin/python" -m pip install -q --upgrade pip
  "$VENV/bin/python" -m pip install -q -r "$ROOT/requirements.txt"
  cp "$ROOT/requirements.txt" "$VENV/.fracdamp-requirements"
fi
# shellcheck disable=SC1091
. "$VENV/bin/activate"
export AMENT_PREFIX_PATH="$VIRTUAL_ENV"
# DDS stays on the loopback interface, in a domain of our own unless given.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( $$ % 100 + 1 ))}"
mkdir -p "$ROOT/log"
# scripts/test.sh builds once and sets FRACDAMP_BUILT: the README commands
# its tests run do not rebuild ./install under the tests that use it
if [ "${FRACDAMP_BUILT:-}" != "$ROOT" ]; then
  echo "[setup] colcon build (ROS_DOMAIN_ID=$ROS_DOMAIN_ID)"
  ( cd "$ROOT" && colcon --log-base "$ROOT/log" build --base-paths "$ROOT" \
      --build-base "$ROOT/build" --install-base "$ROOT/install" >"$ROOT/log/colcon-build.txt" 2>&1 ) \
    || { mkdir -p "$ROOT/log"; cat "$ROOT/log/colcon-build.txt"; echo "[setup] colcon build failed"; exit 1; }
fi
# shellcheck disable=SC1091
. "$ROOT/install/setup.bash"
