# Shared by run.sh and merging.sh, sourced from the project root: the
# release binary (`bin`), the work dir that keeps recordings between runs
# (`work`: $ORESIGHT_SCENES_DIR, default /tmp/oresight-scenes), the
# simulated scenes both score, and how a scene's recording is made.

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

# scene_entries WANTED...: the entries ("NAME RIG OPTS") of the scenes and
# of winze-a whose name is among the wanted (all when none), one per line.
scene_entries() {
  local entry name
  for entry in "${scenes[@]}" "winze-a 1"; do
    name=${entry%% *}
    if [ $# -eq 0 ] || printf '%s\n' "$@" | grep -qxF "$name"; then
      echo "$entry"
    fi
  done
}

# scene_recording NAME RIG OPTS: the recording's folder, simulated into
# $work on first use (winze-a is the committed one).
scene_recording() {
  local name=$1 rig=$2 opts=$3
  if [ "$name" = winze-a ]; then
    echo "$PWD/sim-frames/winze-a"
    return
  fi
  local rec="$work/scene-$name"
  if [ ! -d "$rec" ]; then
    echo "simulating $name ($opts, rig $rig)..." >&2
    # shellcheck disable=SC2086 # the options are words
    "$bin" simulate scene --out "$rec" --frames 4 --rig-seed "$rig" $opts >/dev/null
  fi
  echo "$rec"
}

# replay_and_score REC CALIBRATION OUT: replays REC with `--floor auto`
# into OUT (results, labels, replay.log) and scores it there
# (report.json, evaluate.txt).
replay_and_score() {
  local rec=$1 cal=$2 out=$3
  rm -rf "$out"
  mkdir -p "$out"
  "$bin" replay "$rec" --calibration "$cal" --floor auto \
    --results-out "$out/results.jsonl" --labels-out "$out/labels" 2>"$out/replay.log"
  "$bin" evaluate --recording "$rec" --results "$out/results.jsonl" --labels "$out/labels" \
    --json "$out/report.json" >"$out/evaluate.txt"
}
