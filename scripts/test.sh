#!/usr/bin/env bash
# Set up (if needed), lint (ruff) and run the whole test suite (fast tests;
# add -m slow for the long fault suite).  Extra arguments go to pytest.
set -eo pipefail
ROOT="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")/.." && pwd)"
export FRACDAMP_TEST=1             # the tests' packages too (requirements-test.txt)
. "$ROOT/scripts/setup.sh"
cd "$ROOT"
echo "[test] ruff check (configuration: ruff.toml)"
ruff check .
# the tests use the package just built into ./install (one colcon build per run)
export FRACDAMP_BUILT="$ROOT"
# three workers (one DDS domain each) on two cores: a third of the suite's
# time is spent waiting (discovery, real-time runs), which a third worker
# fills (4:10 -> 3:43 unloaded).  The tests of a module that shares a
# recording or a plant stay on one worker (xdist_group), the rest spread.
exec python -m pytest -q -n 3 --dist loadgroup "$@"
