#!/usr/bin/env bash
# Set up, then run the main demo: the paper's three-unicycle leader-follower case study as a
# ROS 2 graph (one process per node, localhost only, its own domain), recorded into a rosbag2
# bag, then drawn from the bag. Figures land in out/demo/figures/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
VENV=${VENV:-.venv}
SCENARIO=config/scenarios/three_unicycles_leader_follower.yaml
mkdir -p out
if [ -e out/demo ]; then      # an earlier demo's bag and figures are kept, moved aside
  kept="out/demo-$(date +%Y%m%d-%H%M%S)"
  mv out/demo "$kept"
  echo "demo: the earlier demo's output is kept in $kept/"
fi
"$VENV/bin/coord" check "$SCENARIO"
code=0
"$VENV/bin/coord" bringup "$SCENARIO" --record out/demo/bag --domain-id "${ROS_DOMAIN_ID:-42}" \
  || code=$?
# exit code 1: the run ended but a step was relaxed or a row went past its tolerance (the
# summary says which); the bag is complete, so draw it anyway and report the code at the end
[ "$code" -le 1 ] || exit "$code"
"$VENV/bin/coord" plot out/demo/bag --out out/demo/figures
echo "demo: bag in out/demo/bag/, figures in out/demo/figures/"
[ "$code" -eq 0 ] || echo "demo: coord bringup reported problems (exit code $code), see above"
exit "$code"
