#!/usr/bin/env bash
# Regenerates the committed recordings in sim-frames/ with oresight's own
# simulator. Deterministic: the same command writes the same bytes.
# BayerRG8 keeps the three full-resolution pairs near 11 MB, as the Triton
# delivers them; config/calibration.toml is the rig's truth (rig seed 1).
set -euo pipefail
cd "$(dirname "$0")/.."
rm -rf sim-frames/winze-a
cargo run --release -- simulate scene --out sim-frames/winze-a --frames 3 --seed 1 --rig-seed 1 --pixel-format BayerRG8 --tof-lens pinhole --rgb-k3 zero
