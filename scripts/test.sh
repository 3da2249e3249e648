#!/usr/bin/env bash
# Set up (if needed), lint (ruff) and run the whole test suite (fast tests;
# add -m slow for the long fault suite).  Extra arguments go to pytest.
set -eo pipefail
ROOT="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")/.." && pwd)"
. "$ROOT/scripts/setup.sh"
cd "$ROOT"
echo "[test] ruff check (configuration: ruff.toml)"
ruff check .
# the tests use the package just built into ./install (one colcon build per run)
export FRACDAMP_INSTALL="$ROOT/install" FRACDAMP_BUILT="$ROOT"
# two workers (one DDS domain each), a test file per worker: a module's
# shared recordings are made once
exec python -m pytest -q -n 2 --dist loadfile "$@"
