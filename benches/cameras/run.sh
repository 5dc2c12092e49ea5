#!/usr/bin/env bash
# The live source at the cameras' full rates, against two fake GigE Vision
# cameras on loopback (Triton 2048x1536 BayerRG8 at 35 fps, Helios2 640x480
# Coord3D_ABCY16 at 30 fps), inside a private network namespace. Prints:
# frames per second per camera and paired, CPU of the acquisition threads,
# end-to-end latency while the cameras outrun the analysis, and the time from
# a camera's return to the first new result. Not a test: figures for notes.
#
#   benches/cameras/run.sh [SECONDS] [RECORDING]
#
# (default 30 s of sim-frames/winze-a; needs unshare and ip). A recording
# with its rig's truth (`truth/calibration.toml`, as `simulate scene`
# writes) is analysed with that calibration, any other with
# config/calibration.toml.
set -euo pipefail
cd "$(dirname "$0")/../.."
SECONDS_RUN=${1:-30}
cargo build --release --quiet
if [ -z "${ORESIGHT_BENCH_NETNS:-}" ]; then
  exec env ORESIGHT_BENCH_NETNS=1 unshare -r -n "$0" "$@"
fi
[ "$(tail -n +3 /proc/net/dev | cut -d: -f1 | tr -d ' ')" = lo ] || { echo "refusing: not in a loopback-only namespace" >&2; exit 1; }
ip link set lo up; ip addr add 127.0.0.2/8 dev lo
B=${ORESIGHT_BENCH_BIN:-$PWD/target/release/oresight}
R=$(realpath "${2:-sim-frames/winze-a}")
CAL=$PWD/config/calibration.toml
[ -f "$R/truth/calibration.toml" ] && CAL=$R/truth/calibration.toml
W=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$W"' EXIT
cat > "$W/oresight.toml" <<TOML
calibration = "$CAL"
[source]
kind = "cameras"
[source.rgb]
camera = "127.0.0.1"
frame_rate_hz = 35.0
packet_size = 8192
[source.tof]
camera = "127.0.0.2"
frame_rate_hz = 30.0
packet_size = 8192
[source.link]
timestamps = "camera"
lost_after_ms = 500
retry_min_ms = 100
retry_max_ms = 200
[publish]
stdout = false
results_file = "$W/results.jsonl"
TOML
"$B" simulate camera --recording "$R" --kind triton --address 127.0.0.1 2>"$W/rgb.err" &
"$B" simulate camera --recording "$R" --kind helios2 --address 127.0.0.2 2>"$W/tof.err" &
TOF=$!
sleep 1.5
ORESIGHT_LOG=warn "$B" run --config "$W/oresight.toml" 2>"$W/daemon.err" &
D=$!
cpu() { # name utime+stime (ticks) of every thread of the daemon
  for t in /proc/$D/task/*; do
    printf '%s %s\n' "$(tr ' ' _ < "$t/comm")" "$(awk '{print $14+$15}' "$t/stat")"
  done
}
sleep 5
cpu > "$W/cpu0"; T0=$(date +%s.%N)
sleep "$SECONDS_RUN"
cpu > "$W/cpu1"; T1=$(date +%s.%N)
# A power cut of the ToF camera, then its return.
kill -9 $TOF; wait $TOF 2>/dev/null || true
sleep 3
"$B" simulate camera --recording "$R" --kind helios2 --address 127.0.0.2 2>"$W/tof2.err" &
until grep -q " on " "$W/tof2.err" 2>/dev/null; do sleep 0.01; done
BACK=$(date +%s%N)
sleep 5
kill -TERM $D; wait $D || true
python3 - "$W" "$T0" "$T1" "$BACK" "$(getconf CLK_TCK)" <<'PY'
import json, sys, collections
w, t0, t1, back, hz = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
span = t1 - t0
def ticks(f):
    d = collections.Counter()
    for line in open(f):
        name, t = line.rsplit(' ', 1)
        d[name] += int(t)
    return d
c0, c1 = ticks(f"{w}/cpu0"), ticks(f"{w}/cpu1")
res = [json.loads(l) for l in open(f"{w}/results.jsonl") if l.strip().endswith('}')]
window = [r for r in res if t0 * 1e9 <= r["rgb_ts_ns"] <= t1 * 1e9]
lat = sorted(r["latency_ms"] for r in window)
pct = lambda p: lat[min(len(lat) - 1, int(round(p / 100 * (len(lat) - 1))))] if lat else float('nan')
after = [r for r in res if r["tof_ts_ns"] > back]
err = open(f"{w}/daemon.err").read()
print(f"window {span:.1f} s (after 5 s of warm-up), 2048x1536 at 35 fps + 640x480 Coord3D_ABCY16 at 30 fps, 8192-byte packets")
for line in err.splitlines():
    if line.startswith(("rgb camera:", "tof camera:", "pairs:", "frames ")):
        print("  " + line)
print(f"results in the window: {len(window)} ({len(window) / span:.2f}/s); latency p50 {pct(50):.1f} ms, p99 {pct(99):.1f} ms, max {lat[-1] if lat else float('nan'):.1f} ms")
print("CPU over the window, % of one core, by thread name:")
for name in sorted(c1, key=lambda n: -(c1[n] - c0.get(n, 0))):
    d = (c1[name] - c0.get(name, 0)) / hz / span * 100
    if d >= 0.5:
        print(f"  {name:<20} {d:6.1f}")
if after:
    first = min(r["tof_ts_ns"] for r in after)
    print(f"ToF camera back (answering) -> first new result: its frame taken {(first - back) / 1e6:.0f} ms after, "
          f"published {(first - back) / 1e6 + after[0]['latency_ms']:.0f} ms after")
else:
    print("no result after the ToF camera returned")
PY
