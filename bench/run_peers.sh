#!/usr/bin/env bash
# The peer comparison in its own environment (.venv-bench): ROSS and
# pycaputo are benchmark-only, never test dependencies.
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv-bench"
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q --upgrade pip
  "$VENV/bin/pip" install -q numpy==2.4.6 scipy==1.17.1 "ross-rotordynamics==2.3.0" "plotly<6" "pycaputo==0.10.3"
fi
exec "$VENV/bin/python" "$ROOT/bench/bench_peers.py" "$@"
