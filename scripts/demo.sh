#!/usr/bin/env bash
# Set up everything (venv, wheels, interfaces) and run the main job:
# .venv/bin/armdyn_demo with the given arguments.
set -Eeuo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"

bash "$ROOT/scripts/setup.sh"

if [[ ! -x "$VENV/bin/armdyn_demo" ]]; then
  echo "[demo] ERROR: $VENV/bin/armdyn_demo is missing (scripts/setup.sh should have installed it)" >&2
  exit 1
fi
if ! "$VENV/bin/python" -c 'import importlib.util, sys; sys.exit(importlib.util.find_spec("armdyn_ros.demo.demo") is None)' 2>/dev/null; then
  echo "[demo] ERROR: the entry point armdyn_demo = armdyn_ros.demo.demo:main has no module armdyn_ros/demo/demo.py yet" >&2
  exit 1
fi

export MPLBACKEND="${MPLBACKEND:-Agg}"   # plots go to files; no display needed
cd "$ROOT"
exec "$VENV/bin/armdyn_demo" "$@"
