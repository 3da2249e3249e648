#!/usr/bin/env bash
# The suite beside a competing load, once: a clean clone of this checkout
# (its committed HEAD) in a temporary folder, two busy processes keeping
# both cores at 100 %, `.ci/run` there; the load is stopped by its PIDs and
# the pytest summary printed.  Exit code: that of `.ci/run`.
set -eo pipefail
ROOT="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")/.." && pwd)"
TMP="$(mktemp -d)"
git clone -q "$ROOT" "$TMP/fracdamp_ros"
python3 -c 'while True: pass' & LOAD1=$!
python3 -c 'while True: pass' & LOAD2=$!
trap 'kill "$LOAD1" "$LOAD2" 2>/dev/null || true' EXIT
start=$(date +%s)
set +e
"$TMP/fracdamp_ros/.ci/run" >"$TMP/ci.log" 2>&1
rc=$?
set -e
kill "$LOAD1" "$LOAD2" 2>/dev/null || true
echo "[under load] .ci/run exit $rc after $(( $(date +%s) - start )) s (log: $TMP/ci.log)"
grep -E "^(FAILED|ERROR)|[0-9]+ (passed|failed)" "$TMP/ci.log" | tail -20 || true
exit $rc
