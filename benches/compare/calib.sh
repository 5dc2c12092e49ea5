#!/usr/bin/env bash
# Cross-checks oresight's calibration against OpenCV (findCirclesGrid,
# calibrateCamera, solvePnP SQPNP) on the same simulated calibration
# recordings, both scored against the true rig by `oresight evaluate`.
# Not part of the tests: it installs from PyPI and renders recordings.
# Usage: benches/compare/calib.sh [RECORDING ...]  (default: two 15-view recordings)
set -euo pipefail
cd "$(dirname "$0")/../.."
work=${ORESIGHT_COMPARE_DIR:-/tmp/oresight-compare}
mkdir -p "$work"
if [ ! -x "$work/venv/bin/python" ]; then
  python3 -m venv "$work/venv"
  "$work/venv/bin/pip" install -q "numpy<2" opencv-python-headless
fi
cargo build --release --quiet
bin=target/release/oresight
if [ $# -eq 0 ]; then
  for spec in "circles 1" "acircles 2"; do
    set -- $spec
    out="$work/calib-$1-distorted"
    [ -d "$out" ] || "$bin" simulate calibration --out "$out" --views 15 --board "$1" --seed "$2" >/dev/null 2>&1
  done
  set -- "$work/calib-circles-distorted" "$work/calib-acircles-distorted"
fi
"$work/venv/bin/python" benches/compare/calib.py "$bin" "$@"
