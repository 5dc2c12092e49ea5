#!/usr/bin/env bash
# What `classify`'s verdict confidence is fitted on, and what it is worth.
# Replays the tune split, the calibration set (split.sh calib: the tune
# ranges, other seeds) and the test split, then, over their matched
# regions (`oresight
# evaluate`'s matches joined to the results): fits the logistic of
# `classify::verdict_confidence` (whether the class is right, against the
# relief's margin |ln(r / pile_relief_ratio)|, the edge feature agreeing or
# disagreeing beyond its margin, and ln(points / 100); L2 1.0) on tune
# and calib together, and prints the reliability of the build's own
# confidence on both sets. Needs python3 with numpy (pip install numpy).
# Not part of the tests: about 15 minutes the first time, 5 after.
set -euo pipefail
cd "$(dirname "$0")/../.."
bash benches/scenes/split.sh tune >/dev/null
bash benches/scenes/split.sh calib >/dev/null
bash benches/scenes/split.sh test >/dev/null
python3 - "${ORESIGHT_SCENES_DIR:-/tmp/oresight-scenes}" <<'PY'
import glob, json, math, sys
import numpy as np

work = sys.argv[1]
T, E, EDGE_MARGIN = 1.4, 0.3, 0.1  # the default [classify] thresholds

def matched(split):
    """(features, right, confidence) of every matched region of a split."""
    out = []
    for run in sorted(glob.glob(f"{work}/split-run-{split}*")):
        res = {}
        for line in open(f"{run}/results.jsonl"):
            r = json.loads(line)
            res[r["frame"]] = {g["id"]: g for g in r["regions"]}
        for f in json.load(open(f"{run}/report.json"))["frames"]:
            for m in f["matches"]:
                g = res[f["frame"]][m["region_id"]]
                pile = g["class"] == "pile"
                rel, e = g["relief_ratio"], g["edge_short_ratio"]
                margin = abs(math.log(rel / T)) if rel else 0.0
                vote = 0
                if e is not None and abs(e - E) > EDGE_MARGIN:
                    vote = 1 if (e >= E) == pile else -1
                x = [1.0, margin, float(vote > 0), float(vote < 0),
                     math.log(max(g["points"], 1) / 100)]
                out.append((x, int(m["truth_class"] == m["region_class"]), g["confidence"]))
    return out

def fit(rows, l2=1.0):
    a = np.array([x for x, _, _ in rows]); y = np.array([t for _, t, _ in rows])
    w = np.zeros(a.shape[1])
    for _ in range(200):
        p = 1 / (1 + np.exp(-a @ w))
        g = a.T @ (p - y) + l2 * w
        h = a.T @ (a * (p * (1 - p))[:, None]) + l2 * np.eye(len(w))
        w -= np.linalg.solve(h, g)
    return w

def reliability(name, rows):
    y = np.array([t for _, t, _ in rows]); c = np.array([k for _, _, k in rows])
    print(f"{name}: {len(y)} matched, {len(y) - y.sum()} of the wrong class, "
          f"Brier {((c - y) ** 2).mean():.4f}")
    for lo, hi in [(0, .5), (.5, .6), (.6, .7), (.7, .8), (.8, .9), (.9, 1.0001)]:
        m = (c >= lo) & (c < hi)
        if m.any():
            print(f"  confidence {lo:.1f}-{min(hi, 1):.1f}: {y[m].sum()}/{m.sum()} right, "
                  f"mean confidence {c[m].mean():.2f}")

fitted, test = matched("tune") + matched("calib"), matched("test")
w = fit(fitted)
print("fitted on tune and calib: bias %.2f, per margin %.2f, edges agree %.2f, "
      "edges disagree %.2f, per ln points %.2f" % tuple(w))
reliability("tune and calib (fitted on)", fitted)
reliability("test (held back)", test)
PY
