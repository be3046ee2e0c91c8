#!/usr/bin/env bash
# Set up, then run the main demo: the paper's three-unicycle leader-follower case study,
# simulated offline, checked, and drawn. Figures land in out/demo/figures/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
VENV=${VENV:-.venv}
SCENARIO=config/scenarios/three_unicycles_leader_follower.yaml
"$VENV/bin/coord" check "$SCENARIO"
"$VENV/bin/coord" sim "$SCENARIO" --out out/demo
"$VENV/bin/coord" plot out/demo --out out/demo/figures
echo "demo: figures in out/demo/figures/, time series in out/demo/timeseries.csv"
