#!/usr/bin/env bash
# The end-to-end evaluation of the analysis (issue 7's figures) on simulated
# recordings: two rigs are calibrated from simulated board views, twenty
# scenes of those rigs are simulated and replayed with `--floor auto`, and
# `oresight evaluate` scores each run against the truth. A-H and the
# committed sim-frames/winze-a are the set the analysis was tuned on; I-T
# were made later with new seeds and new mixes of light, dust, height and
# rock counts, to see whether it holds on scenes it was not tuned on.
# Not part of the tests: it takes about a quarter of an hour.
# Usage: benches/scenes/run.sh [NAME ...]  (default: all; work dir
# $ORESIGHT_SCENES_DIR, default /tmp/oresight-scenes, reused between runs)
set -euo pipefail
cd "$(dirname "$0")/../.."
# shellcheck source=benches/scenes/common.sh
source benches/scenes/common.sh
want=("$@")

# One calibration per rig, from 15 simulated board views.
for rig in 1 2; do
  cal="$work/calibration-rig$rig.toml"
  if [ ! -f "$cal" ]; then
    echo "calibrating rig $rig..." >&2
    "$bin" simulate calibration --out "$work/calib-rig$rig" --views 15 --seed $((rig == 1 ? 1 : 5)) --rig-seed $rig >/dev/null
    "$bin" calibrate "$work/calib-rig$rig" --out "$cal" >"$work/calibration-rig$rig.log" 2>&1
  fi
done

mapfile -t runs < <(scene_entries "${want[@]}")
total=${#runs[@]}
k=0
for entry in "${runs[@]}"; do
  read -r name rig opts <<<"$entry"
  k=$((k + 1))
  rec=$(scene_recording "$name" "$rig" "$opts")
  echo "[$k/$total] replaying and scoring $name..." >&2
  out="$work/run-$name"
  replay_and_score "$rec" "$work/calibration-rig$rig.toml" "$out"
  echo "== $name (rig $rig${opts:+, $opts})"
  sed -n '/^overall/,$p' "$out/evaluate.txt"
done
echo >&2
echo "reports: $work/run-*/report.json and evaluate.txt" >&2
