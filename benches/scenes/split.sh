#!/usr/bin/env bash
# The tune/test split of issue 27: perception scored on two sets of
# simulated scenes drawn from ranges that do not overlap. A rule or
# parameter is chosen on `tune` and kept only if `test` improves; both are
# reported. Tune: piles 0.2-1.2 m of 3-8 cm pieces, rocks 0.15-0.8 m, harsh
# lamps. Test: spreads 1.2-2.5 m and heaps 0.2-0.5 m, of 1.5-3 cm or 8-15 cm
# pieces, rocks 0.15-0.3 m or 0.8-1.5 m, even light or dust, other rigs and
# camera heights. The fifth and sixth of each split vary the imaging, from
# ranges the other split does not use: tune a moderately dim lamp, light
# grain, focus blur 0.6-1 px and JPEG 85; test a very dim lamp, coarse
# grain, blur 1.4-1.8 px, JPEG 50, Bayer. Every scene uses `--wide`
# (cones and spreads at 5-40 degrees) and is scored against its true
# calibration, `--floor auto`.
# Not part of the tests: about 10 minutes the first time (simulating), 2
# after. Usage: benches/scenes/split.sh [tune|test|calib|looks|round|stacked|stune]
# (default tune and test; calib: the confidence calibration set below;
# looks: the test scenes under other looks; round: the test scenes with
# boulders; stacked: the test scenes with rocks on rocks; stune: the tune
# scenes with rocks on rocks; work dir
# $ORESIGHT_SCENES_DIR, default /tmp/oresight-scenes)
set -euo pipefail
cd "$(dirname "$0")/../.."
# shellcheck source=benches/scenes/common.sh
source benches/scenes/common.sh

# name, then `simulate scene` options.
tune=(
  "tune1 --seed 101 --rig-seed 2 --height-m 5 --light harsh --pile-diameter-m 0.2..1.2 --piece-m 0.03..0.08 --rock-diameter-m 0.15..0.8"
  "tune2 --seed 102 --rig-seed 1 --height-m 6 --light harsh --pile-diameter-m 0.2..1.2 --piece-m 0.03..0.08 --rock-diameter-m 0.15..0.8"
  "tune3 --seed 103 --rig-seed 2 --height-m 4 --light harsh --pile-diameter-m 0.2..1.2 --piece-m 0.03..0.08 --rock-diameter-m 0.15..0.8"
  "tune4 --seed 104 --rig-seed 1 --height-m 5 --light harsh --pile-diameter-m 0.2..1.2 --piece-m 0.03..0.08 --rock-diameter-m 0.15..0.8"
  "tune5 --seed 105 --rig-seed 2 --height-m 5 --light harsh --pile-diameter-m 0.2..1.2 --piece-m 0.03..0.08 --rock-diameter-m 0.15..0.8 --lamp-level 0.3 --floor-grain 0.15 --focus-blur-px 1.0"
  "tune6 --seed 106 --rig-seed 1 --height-m 5.5 --light harsh --pile-diameter-m 0.2..1.2 --piece-m 0.03..0.08 --rock-diameter-m 0.15..0.8 --lamp-level 1 --focus-blur-px 0.6 --jpeg-quality 85"
)
# The confidence calibration set: the tune ranges, other seeds
# (benches/scenes/confidence.sh fits `classify`'s verdict confidence on it).
calib=(
  "calib1 --seed 111 --rig-seed 2 --height-m 5 --light harsh --pile-diameter-m 0.2..1.2 --piece-m 0.03..0.08 --rock-diameter-m 0.15..0.8"
  "calib2 --seed 112 --rig-seed 1 --height-m 6 --light harsh --pile-diameter-m 0.2..1.2 --piece-m 0.03..0.08 --rock-diameter-m 0.15..0.8"
  "calib3 --seed 113 --rig-seed 2 --height-m 4 --light harsh --pile-diameter-m 0.2..1.2 --piece-m 0.03..0.08 --rock-diameter-m 0.15..0.8"
  "calib4 --seed 114 --rig-seed 1 --height-m 5 --light harsh --pile-diameter-m 0.2..1.2 --piece-m 0.03..0.08 --rock-diameter-m 0.15..0.8"
  "calib5 --seed 115 --rig-seed 2 --height-m 5 --light harsh --pile-diameter-m 0.2..1.2 --piece-m 0.03..0.08 --rock-diameter-m 0.15..0.8 --lamp-level 0.3 --floor-grain 0.15 --focus-blur-px 1.0"
  "calib6 --seed 116 --rig-seed 1 --height-m 5.5 --light harsh --pile-diameter-m 0.2..1.2 --piece-m 0.03..0.08 --rock-diameter-m 0.15..0.8 --lamp-level 1 --focus-blur-px 0.6 --jpeg-quality 85"
  "calib7 --seed 121 --rig-seed 2 --height-m 5 --light harsh --pile-diameter-m 0.2..1.2 --piece-m 0.03..0.08 --rock-diameter-m 0.15..0.8"
  "calib8 --seed 122 --rig-seed 1 --height-m 6 --light harsh --pile-diameter-m 0.2..1.2 --piece-m 0.03..0.08 --rock-diameter-m 0.15..0.8"
  "calib9 --seed 123 --rig-seed 2 --height-m 4 --light harsh --pile-diameter-m 0.2..1.2 --piece-m 0.03..0.08 --rock-diameter-m 0.15..0.8"
  "calib10 --seed 124 --rig-seed 1 --height-m 5 --light harsh --pile-diameter-m 0.2..1.2 --piece-m 0.03..0.08 --rock-diameter-m 0.15..0.8"
  "calib11 --seed 125 --rig-seed 2 --height-m 5 --light harsh --pile-diameter-m 0.2..1.2 --piece-m 0.03..0.08 --rock-diameter-m 0.15..0.8 --lamp-level 0.3 --floor-grain 0.15 --focus-blur-px 1.0"
  "calib12 --seed 126 --rig-seed 1 --height-m 5.5 --light harsh --pile-diameter-m 0.2..1.2 --piece-m 0.03..0.08 --rock-diameter-m 0.15..0.8 --lamp-level 1 --focus-blur-px 0.6 --jpeg-quality 85"
)
test=(
  "test1 --seed 201 --rig-seed 4 --height-m 4 --light even --pile-diameter-m 1.2..2.5 --piece-m 0.08..0.15 --rock-diameter-m 0.8..1.5"
  "test2 --seed 202 --rig-seed 3 --height-m 5 --light even --dust light --pile-diameter-m 0.2..0.5 --piece-m 0.015..0.03 --rock-diameter-m 0.15..0.3"
  "test3 --seed 203 --rig-seed 4 --height-m 6 --light harsh --dust light --pile-diameter-m 1.2..2.5 --piece-m 0.015..0.03 --rock-diameter-m 0.8..1.5"
  "test4 --seed 204 --rig-seed 3 --height-m 7 --light even --pile-diameter-m 0.2..0.5 --piece-m 0.08..0.15 --rock-diameter-m 0.15..0.3"
  "test5 --seed 205 --rig-seed 4 --height-m 4.5 --light even --pile-diameter-m 1.2..2.5 --piece-m 0.015..0.03 --rock-diameter-m 0.15..0.3 --lamp-level 0.05 --floor-grain 0.4 --focus-blur-px 1.8 --jpeg-quality 50"
  "test6 --seed 206 --rig-seed 3 --height-m 6 --light harsh --pile-diameter-m 0.2..0.5 --piece-m 0.08..0.15 --rock-diameter-m 0.8..1.5 --lamp-level 0.15 --focus-blur-px 1.4 --pixel-format BayerRG8"
)
# The test scenes again, the same layouts under other looks: mineral
# colours (basalt to limestone, oxidised ore, the floor's own rock), two to
# four lamps, wet sheen. Each `looksN` pairs with `testN`.
looks=(
  "looks1 ${test[0]#test1 } --minerals --lamps 2"
  "looks2 ${test[1]#test2 } --minerals --wet 0.3"
  "looks3 ${test[2]#test3 } --lamps 4 --wet 0.5"
  "looks4 ${test[3]#test4 } --minerals --lamps 3"
  "looks5 ${test[4]#test5 } --minerals --wet 0.2 --lamps 2"
  "looks6 ${test[5]#test6 } --minerals --lamps 4 --wet 0.4"
)
# The test scenes with every rock a rounded boulder (`--boulders 1`) in
# place of its faceted block: `roundN` pairs with `testN`.
round=()
for entry in "${test[@]}"; do round+=("round${entry#test} --boulders 1"); done
# The test scenes with a smaller rock lying on top of half the rocks
# (`--stacked 0.5`): `stackedN` pairs with `testN`.
stacked=()
for entry in "${test[@]}"; do stacked+=("stacked${entry#test} --stacked 0.5"); done
# The tune scenes with rocks on rocks, for choosing what keeps them apart
# (`stuneN` pairs with `tuneN`); `stacked` is then their test.
stune=()
for entry in "${tune[@]}"; do stune+=("stune${entry#tune} --stacked 0.5"); done

run_split() {
  local split=$1
  shift
  local entry name opts rec out
  for entry in "$@"; do
    read -r name opts <<<"$entry"
    rec="$work/split-$name"
    if [ ! -d "$rec" ]; then
      echo "simulating $name..." >&2
      # shellcheck disable=SC2086 # the options are words
      "$bin" simulate scene --out "$rec" --frames 2 --ore 6 --piles 2 --wide $opts >/dev/null
    fi
    out="$work/split-run-$name"
    echo "replaying and scoring $name ($split)..." >&2
    replay_and_score "$rec" "$rec/truth/calibration.toml" "$out"
    echo "== $name ($split): $opts"
    sed -n '/^overall/,$p' "$out/evaluate.txt"
  done
}

want=${1:-both}
if [ "$want" = tune ] || [ "$want" = both ]; then run_split tune "${tune[@]}"; fi
if [ "$want" = test ] || [ "$want" = both ]; then run_split test "${test[@]}"; fi
if [ "$want" = calib ]; then run_split calib "${calib[@]}"; fi
if [ "$want" = looks ]; then run_split looks "${looks[@]}"; fi
if [ "$want" = round ]; then run_split round "${round[@]}"; fi
if [ "$want" = stacked ]; then run_split stacked "${stacked[@]}"; fi
if [ "$want" = stune ]; then run_split stune "${stune[@]}"; fi
