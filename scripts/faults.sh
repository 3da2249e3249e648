#!/usr/bin/env bash
# The whole fault suite (fast and slow: a one-minute flood at 10 kHz and an
# hour simulated in sim-time mode), printing its measured figures.
# CI runs only the fast part (scripts/test.sh).
set -eo pipefail
ROOT="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")/.." && pwd)"
. "$ROOT/scripts/setup.sh"
cd "$ROOT"
exec python -m pytest -q -s -m "slow or not slow" test/test_reliability.py "$@"
