#!/usr/bin/env bash
# The 2D stages across image statistics (issue 27, point 4): one scene
# (seed 501, rig 1, `--wide`, six rocks and two piles) rendered through
# different imaging - the first recordings' noise, the IMX265 photon model
# at full, a tenth and 3% of the light, a gravelly floor, a soft focus,
# JPEG, Bayer; two and four lamps, wet sheen, mineral colours - then replayed with its true calibration (`--floor auto`)
# and scored by `oresight evaluate --outline-visibility`. One line per
# variant: the share of true outline with an edge pixel within the
# tolerance, edge pixels per frame and the share of them off every true
# boundary, mean-shift's regions before merging with the L* noise and the
# edge spread `segment` reads, and ore and piles found.
# Not part of the tests: about five minutes the first time (rendering),
# two after. Usage: benches/scenes/imaging.sh  (work dir as run.sh)
set -euo pipefail
cd "$(dirname "$0")/../.."
# shellcheck source=benches/scenes/common.sh
source benches/scenes/common.sh

# name, then the imaging options.
variants=(
  "first-noise"
  "lamp-1 --lamp-level 1"
  "lamp-0.1 --lamp-level 0.1"
  "lamp-0.03 --lamp-level 0.03"
  "grain-0.3 --floor-grain 0.3"
  "grain-dim --floor-grain 0.3 --lamp-level 0.1"
  "blur-1.5 --focus-blur-px 1.5"
  "jpeg-60 --jpeg-quality 60"
  "bayer-dim --pixel-format BayerRG8 --lamp-level 0.1"
  "lamps-2 --lamps 2"
  "lamps-4 --lamps 4"
  "wet-0.5 --wet 0.5"
  "minerals --minerals"
  "minerals-wet-3 --minerals --wet 0.3 --lamps 3"
)

printf '%-12s %-8s %-22s %-34s %s\n' variant outline "edge px, off boundary" "regions before, L* noise, spread" "ore, piles (right/true of found)"
for entry in "${variants[@]}"; do
  read -r name opts <<<"$entry"
  rec="$work/imaging-$name"
  if [ ! -d "$rec" ]; then
    echo "rendering $name..." >&2
    # shellcheck disable=SC2086 # the options are words
    "$bin" simulate scene --out "$rec" --frames 1 --seed 501 --rig-seed 1 --wide \
      --ore 6 --piles 2 $opts >/dev/null 2>&1
  fi
  out="$work/imaging-run-$name"
  rm -rf "$out"
  mkdir -p "$out"
  "$bin" replay "$rec" --calibration "$rec/truth/calibration.toml" --floor auto \
    --results-out "$out/results.jsonl" --labels-out "$out/labels" 2>"$out/replay.log"
  "$bin" evaluate --recording "$rec" --results "$out/results.jsonl" --labels "$out/labels" \
    --outline-visibility >"$out/evaluate.txt"
  # A vanishing --hr-per-noise measures the noise without moving hr.
  seg=$("$bin" segment "$rec" --labels-out "$out/segment" --hr-per-noise 1e-9 2>&1 | tail -1)
  outline=$(awk '/outline shown/ { for (i = 1; i < NF; i++) if ($i == "px" && $(i + 1) == "on") print $(i + 2) }' "$out/evaluate.txt")
  edges=$(awk '/^  edges/ { print $2 ", " $7 }' "$out/evaluate.txt")
  # "N regions (B before merging, hr H for L* noise S, E edge pixels, edge spread P px)"
  regions=$(sed -E 's/.*\(([0-9]+) before merging, hr [0-9.]+ for L\* noise ([0-9.]+), [0-9]+ edge pixels, edge spread ([0-9.]+) px.*/\1, \2, \3/' <<<"$seg")
  found() { grep -E "^  $1 " "$out/evaluate.txt" | sed -E 's/.*\(([0-9]+) true, ([0-9]+) found, ([0-9]+) right\)/\3\/\1 of \2/'; }
  printf '%-12s %-8s %-22s %-34s %s, %s\n' "$name" "$outline" "$edges" "$regions" "$(found ore)" "$(found pile)"
done
