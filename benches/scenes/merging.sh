#!/usr/bin/env bash
# Edge-supported merging's trade-off (issue 5's segmentation figures) on the
# simulated scenes of run.sh and the committed sim-frames/winze-a: every
# recording is segmented by mean-shift alone and then merged at each t_c,
# and `oresight evaluate` scores the label images against the truth. One
# line per stage: regions per true rock (>= 5% of it), the share of a rock
# its largest region covers, boundary recall of the rock outlines within
# 3 px, and ARI, each the mean over the recordings.
# Not part of the tests: it takes about three and a half minutes (more the
# first time, when the scenes are simulated).
# Usage: benches/scenes/merging.sh [T_C ...]  (default: 0 0.1 0.3 0.5 0.7
# 0.9; other [segment]/[edges] keys from config/oresight.toml; scenes from
# $ORESIGHT_SCENES (names, default all), work dir as run.sh)
set -euo pipefail
cd "$(dirname "$0")/../.."
# shellcheck source=benches/scenes/common.sh
source benches/scenes/common.sh
read -r -a want <<<"${ORESIGHT_SCENES:-}"
values=("$@")
[ ${#values[@]} -eq 0 ] && values=(0 0.1 0.3 0.5 0.7 0.9)

recordings=()
while read -r name rig opts; do
  recordings+=("$(scene_recording "$name" "$rig" "$opts")")
done < <(scene_entries "${want[@]}")

# score STAGE LABEL [SEGMENT OPTIONS...]: one table line, the means over
# the recordings.
score() {
  local stage=$1 label=$2
  shift 2
  local sums="" k=0 rec name labels
  for rec in "${recordings[@]}"; do
    k=$((k + 1))
    name=$(basename "$rec")
    echo "[$label: $k/${#recordings[@]}] $name" >&2
    labels="$work/merging/${label// /-}/$name"
    rm -rf "$labels"
    mkdir -p "$labels"
    "$bin" segment "$rec" --stage "$stage" --labels-out "$labels" "$@" 2>"$labels.log" ||
      { cat "$labels.log" >&2; exit 1; }
    # "rocks  R regions per rock (...), largest region covers C of a rock,
    # boundary recall within 3 px B" and "segmentation   ARI A, VI ...".
    sums+=$("$bin" evaluate --recording "$rec" --labels "$labels" | awk '
      /^  segmentation/ { ari = $3 + 0 }
      /^  rocks/ {
        rpr = $2; recall = $NF
        for (i = 1; i < NF; i++) if ($i == "covers") cover = $(i + 1)
      }
      END { print rpr, cover, recall, ari }')$'\n'
  done
  awk -v label="$label" '
    NF == 4 && $1 != "-" { n++; for (i = 1; i <= 4; i++) s[i] += $i }
    END {
      if (n == 0) { printf "%-12s no rocks scored\n", label; exit }
      printf "%-12s %6.2f %8.3f %8.3f %6.3f   (%d recordings)\n",
        label, s[1] / n, s[2] / n, s[3] / n, s[4] / n, n
    }' <<<"$sums"
}

table=$(printf '%-12s %6s %8s %8s %6s\n' stage rpr cover recall ARI)$'\n'
table+=$(score meanshift mean-shift)$'\n'
for t in "${values[@]}"; do
  table+=$(score merged "t_c $t" --t-c "$t")$'\n'
done
echo >&2
echo "rpr: regions per true rock covering >= 5% of it; cover: its largest region's share; recall: of the rock outlines, within 3 px"
printf '%s' "$table"
