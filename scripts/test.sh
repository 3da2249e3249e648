#!/usr/bin/env bash
# Set up (if needed) and run the whole test suite (fast tests; add -m slow
# for the long fault suite).  Extra arguments go to pytest.
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
. "$ROOT/scripts/setup.sh"
cd "$ROOT"
exec python -m pytest -q "$@"
