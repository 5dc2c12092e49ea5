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
work=${ORESIGHT_SCENES_DIR:-/tmp/oresight-scenes}
mkdir -p "$work"
cargo build --release --quiet
bin=$PWD/target/release/oresight

# name, rig seed, then `simulate scene` options.
scenes=(
  "A 1 --seed 101"
  "B 1 --seed 102 --light even --ore 7"
  "C 1 --seed 103 --dust light --winze"
  "D 1 --seed 104 --dust heavy --piles 2"
  "E 1 --seed 105 --height-m 4.5 --pixel-format BayerRG8"
  "F 2 --seed 201"
  "G 2 --seed 202 --winze --ore 6"
  "H 2 --seed 203 --light even --dust light --piles 2"
  "I 1 --seed 301 --ore 9 --piles 2 --winze --dust light --height-m 5.5"
  "J 2 --seed 302 --light even --ore 3 --piles 3 --height-m 4"
  "K 1 --seed 303 --dust heavy --winze --height-m 6 --pixel-format BayerRG8"
  "L 2 --seed 304 --ore 10 --piles 0"
  "M 1 --seed 305 --ore 1 --piles 1 --light even --height-m 4.5"
  "N 2 --seed 306 --ore 7 --piles 2 --dust heavy --height-m 5.8"
  "O 1 --seed 401 --ore 12 --piles 2 --height-m 4.2"
  "P 2 --seed 402 --ore 6 --piles 3 --dust light --light even --winze"
  "Q 1 --seed 403 --ore 4 --piles 0 --dust heavy --height-m 6.5"
  "R 2 --seed 404 --ore 8 --piles 1 --light harsh --height-m 4.8 --pixel-format BayerRG8"
  "S 1 --seed 405 --ore 2 --piles 2 --light even --dust heavy --winze"
  "T 2 --seed 406 --ore 9 --piles 2 --height-m 5.2 --dust light"
)
want=("$@")
picked() { [ ${#want[@]} -eq 0 ] && return 0; for w in "${want[@]}"; do [ "$w" = "$1" ] && return 0; done; return 1; }

# One calibration per rig, from 15 simulated board views.
for rig in 1 2; do
  cal="$work/calibration-rig$rig.toml"
  if [ ! -f "$cal" ]; then
    echo "calibrating rig $rig..." >&2
    "$bin" simulate calibration --out "$work/calib-rig$rig" --views 15 --seed $((rig == 1 ? 1 : 5)) --rig-seed $rig >/dev/null
    "$bin" calibrate "$work/calib-rig$rig" --out "$cal" >"$work/calibration-rig$rig.log" 2>&1
  fi
done

runs=()
for entry in "${scenes[@]}" "winze-a 1"; do
  read -r name rig opts <<<"$entry"
  picked "$name" || continue
  runs+=("$name $rig $opts")
done
total=${#runs[@]}
k=0
for entry in "${runs[@]}"; do
  read -r name rig opts <<<"$entry"
  k=$((k + 1))
  if [ "$name" = winze-a ]; then
    rec=$PWD/sim-frames/winze-a
  else
    rec="$work/scene-$name"
    if [ ! -d "$rec" ]; then
      echo "[$k/$total] simulating $name ($opts, rig $rig)..." >&2
      # shellcheck disable=SC2086 # the options are words
      "$bin" simulate scene --out "$rec" --frames 4 --rig-seed "$rig" $opts >/dev/null
    fi
  fi
  echo "[$k/$total] replaying and scoring $name..." >&2
  out="$work/run-$name"
  rm -rf "$out"
  mkdir -p "$out"
  "$bin" replay "$rec" --calibration "$work/calibration-rig$rig.toml" --floor auto \
    --results-out "$out/results.jsonl" --labels-out "$out/labels" 2>"$out/replay.log"
  "$bin" evaluate --recording "$rec" --results "$out/results.jsonl" --labels "$out/labels" \
    --json "$out/report.json" >"$out/evaluate.txt"
  echo "== $name (rig $rig${opts:+, $opts})"
  sed -n '/^overall/,$p' "$out/evaluate.txt"
done
echo >&2
echo "reports: $work/run-*/report.json and evaluate.txt" >&2
