#!/usr/bin/env bash
# Set up (if needed), lint (ruff) and run the whole test suite (fast tests;
# add -m slow for the long fault suite).  Extra arguments go to pytest.
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
. "$ROOT/scripts/setup.sh"
cd "$ROOT"
echo "[test] ruff check (configuration: ruff.toml)"
ruff check .
exec python -m pytest -q "$@"
