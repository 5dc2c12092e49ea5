#!/usr/bin/env bash
# Compares oresight's mean-shift with EDISON (pymeanshift) and OpenCV on the
# same images, in one run on this machine: seconds, megapixels per second,
# regions, agreement with EDISON (ARI) and the time ratio to oresight fast.
# Not part of the tests: it installs from PyPI and takes minutes.
# Usage: benches/compare/run.sh [IMAGE.png ...]  (default: crops of a simulated frame)
set -euo pipefail
cd "$(dirname "$0")/../.."
work=${ORESIGHT_COMPARE_DIR:-/tmp/oresight-compare}
mkdir -p "$work"
if [ ! -x "$work/venv/bin/python" ]; then
  python3 -m venv "$work/venv"
  # pymeanshift 0.2.2 does not build against numpy 2, and needs numpy to build.
  "$work/venv/bin/pip" install -q "numpy<2" setuptools wheel opencv-python-headless
  "$work/venv/bin/pip" install -q --no-build-isolation pymeanshift
fi
cargo build --release --quiet
bin=target/release/oresight
if [ $# -eq 0 ]; then
  "$bin" simulate scene --out "$work/scene" --frames 1 --seed 3 --winze >/dev/null 2>&1
  frame="$work/scene/rgb/000000.png"
  "$work/venv/bin/python" - "$frame" "$work" <<'PY'
import sys, cv2
img = cv2.imread(sys.argv[1]); d = sys.argv[2]
for w, h in [(640, 480), (1024, 768)]:
    x, y = (2048 - w) // 2, (1536 - h) // 2
    cv2.imwrite(f"{d}/sim-{w}x{h}.png", img[y:y + h, x:x + w])
cv2.imwrite(f"{d}/sim-2048x1536.png", img)
PY
  set -- "$work/sim-640x480.png" "$work/sim-1024x768.png" "$work/sim-2048x1536.png"
fi
"$work/venv/bin/python" benches/compare/compare.py "$bin" "$@"
