#!/usr/bin/env bash
# Set up, then run the whole test suite (what CI runs). Extra arguments go to pytest.
# Two workers: the ROS 2 tests one after another on one (test/conftest.py), the others on both.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
VENV=${VENV:-.venv}
exec "$VENV/bin/python" -m pytest -n 2 --dist loadgroup "$@"
