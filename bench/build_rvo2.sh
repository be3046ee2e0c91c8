#!/usr/bin/env bash
# Build ORCA's RVO2 library and its Python bindings into this checkout's venv, for
# bench/bench_liveness.py. RVO2 ships as C++ source (cmake) with a Cython module.
#   bash bench/build_rvo2.sh [SRC]
# SRC: a checkout of https://github.com/sybrenstuvel/Python-RVO2 (cloned when not given).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
py="$here/.venv/bin/python"
[ -x "$py" ] || { echo "no venv at $here/.venv: run bash scripts/setup.sh first" >&2; exit 1; }
command -v cmake >/dev/null || { echo "cmake is needed to build RVO2" >&2; exit 1; }
src="${1:-}"
if [ -z "$src" ]; then
    src="$(mktemp -d)/Python-RVO2"
    git clone --depth 1 https://github.com/sybrenstuvel/Python-RVO2 "$src"
fi
work="$(mktemp -d)"
cp -r "$src"/. "$work"/            # its build writes into the tree: build a copy
rm -rf "$work/build"
"$py" -m pip install -q Cython wheel
"$py" -m pip install -q --no-build-isolation "$work"
"$py" -c 'import rvo2; print("rvo2 built:", rvo2.__file__)'
