#!/usr/bin/env bash
# The whole benchmark suite, then the README's performance section.
#   bench/run_all.sh            (about 15 min: the node runs 10 min in real time)
#   NODE_SECONDS=60 bench/run_all.sh   (a shorter node run)
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
. "$ROOT/scripts/setup.sh"
cd "$ROOT"
python bench/bench_core.py
python bench/bench_substeps.py
python bench/bench_sweep.py
python bench/bench_node.py --seconds "${NODE_SECONDS:-600}"
python bench/bench_node.py --seconds 60 --end-rate 100 --fast-seconds 0 --extra
bench/run_peers.sh
python bench/bench_closed_loop.py --seconds 30 --repeats 3
python bench/bench_bearing_changes.py
python bench/bench_identify.py
python bench/bench_identify_coverage.py
python bench/bench_rotor.py
python bench/bench_rotor_time.py
python bench/bench_rotor_node.py
python bench/bench_adapter.py
python bench/bench_flood.py
python bench/bench_tick.py
python bench/report.py
