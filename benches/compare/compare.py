"""Times EDISON (pymeanshift), OpenCV's pyrMeanShiftFiltering + labelling and
oresight's segment on the same images, and scores each against EDISON with
the adjusted Rand index. Prints one table. Run by run.sh."""
import os, subprocess, sys, time
import cv2
import numpy as np
import pymeanshift as pms

HS, HR, M = 7, 6.5, 50
ORESIGHT = sys.argv[1]
IMAGES = sys.argv[2:]


def ari(a, b):
    a = a.ravel().astype(np.int64)
    b = b.ravel().astype(np.int64)
    _, ai = np.unique(a, return_inverse=True)
    _, bi = np.unique(b, return_inverse=True)
    _, nij = np.unique(ai * (bi.max() + 1) + bi, return_counts=True)
    c2 = lambda x: (x * (x - 1) / 2.0).sum()
    idx, sa, sb = c2(nij), c2(np.bincount(ai)), c2(np.bincount(bi))
    tot = len(a) * (len(a) - 1) / 2.0
    exp = sa * sb / tot
    return (idx - exp) / (0.5 * (sa + sb) - exp)


def opencv_segment(bgr, max_level=1):
    # max_level 1 is OpenCV's default (a two-level pyramid: its own speed-up,
    # and the reference for the 30x target); 0 filters every pixel at full
    # resolution, as EDISON does, and is timed as well for comparison.
    filtered = cv2.pyrMeanShiftFiltering(bgr, HS, HR, maxLevel=max_level)
    key = filtered.astype(np.int32)
    key = (key[:, :, 0] << 16) | (key[:, :, 1] << 8) | key[:, :, 2]
    same = np.ones(key.shape, np.uint8)
    same[:, :-1] &= (key[:, :-1] == key[:, 1:])
    same[:-1, :] &= (key[:-1, :] == key[1:, :])
    n, labels = cv2.connectedComponents(same, connectivity=4)
    return labels, n


def oresight_segment(path, mode, out, stage="meanshift"):
    # Median of 21 runs in one process: a daemon segments frame after frame,
    # so thread start-up and first-touch page faults are not per frame. With
    # 5 runs, the median of one process ranged from 34 to 65 ms at 2048x1536
    # on this shared machine; with 21, from 33 to 35 ms.
    r = subprocess.run([ORESIGHT, "segment", path, "--mode", mode, "--labels-out", out, "--stage", stage, "--repeat", "21" if mode == "fast" else "1"], capture_output=True, text=True, check=True)
    secs = float(r.stderr.strip().split(" in ")[-1].split(" s")[0])
    return cv2.imread(out, cv2.IMREAD_UNCHANGED), secs


rows = []
canny_rows = []
for path in IMAGES:
    # pymeanshift hands the array to EDISON as it is, and EDISON's RGB->LUV
    # reads the first channel as red: it needs RGB, not cv2.imread's BGR
    # (fed BGR, it segments an image with red and blue swapped: ARI 0.57
    # against oresight exact on a sim crop, 0.97 fed RGB).
    bgr = cv2.imread(path)
    rgb = np.ascontiguousarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    h, w = bgr.shape[:2]
    mp = w * h / 1e6
    print(f"{os.path.basename(path)} {w}x{h}: EDISON (speedup none)...", file=sys.stderr, flush=True)
    t = time.time()
    _, ed, ed_n = pms.segment(rgb, spatial_radius=HS, range_radius=HR, min_density=M, speedup_level=0)
    t_ed = time.time() - t
    print("  EDISON (high speedup)...", file=sys.stderr, flush=True)
    t = time.time()
    _, edh, edh_n = pms.segment(rgb, spatial_radius=HS, range_radius=HR, min_density=M, speedup_level=2)
    t_edh = time.time() - t
    print("  OpenCV...", file=sys.stderr, flush=True)
    t = time.time()
    cvl, cv_n = opencv_segment(bgr)
    t_cv = time.time() - t
    t = time.time()
    cv0l, cv0_n = opencv_segment(bgr, max_level=0)
    t_cv0 = time.time() - t
    print("  oresight...", file=sys.stderr, flush=True)
    ex, t_ex = oresight_segment(path, "exact", "/tmp/oresight-compare-ex.png")
    fa, t_fa = oresight_segment(path, "fast", "/tmp/oresight-compare-fa.png")
    me, t_me = oresight_segment(path, "fast", "/tmp/oresight-compare-me.png", stage="merged")
    # Yardstick for the edge stage: OpenCV's Canny on the same image (median of 5).
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    canny = []
    for _ in range(5):
        t = time.time()
        cv2.Canny(grey, 50, 150)
        canny.append(time.time() - t)
    canny_rows.append((os.path.basename(path), f"{w}x{h}", sorted(canny)[2], t_me - t_fa))
    for name, secs, labels, n in [
        ("EDISON speedup none", t_ed, ed, ed_n),
        ("EDISON speedup high", t_edh, edh, edh_n),
        ("OpenCV pyrMeanShift+label", t_cv, cvl, cv_n),
        ("OpenCV maxLevel 0 + label", t_cv0, cv0l, cv0_n),
        ("oresight exact", t_ex, ex, len(np.unique(ex))),
        ("oresight fast", t_fa, fa, len(np.unique(fa))),
        ("oresight fast + edge merging", t_me, me, len(np.unique(me))),
    ]:
        rows.append((os.path.basename(path), f"{w}x{h}", name, secs, mp / secs, n, ari(ed, labels), secs / t_fa))

print(f"{'image':<16} {'size':>9} {'method':<29} {'seconds':>8} {'MP/s':>7} {'regions':>7} {'ARI vs EDISON':>13} {'x oresight fast':>15}")
for r in rows:
    print(f"{r[0]:<16} {r[1]:>9} {r[2]:<29} {r[3]:>8.3f} {r[4]:>7.2f} {r[5]:>7} {r[6]:>13.3f} {r[7]:>15.1f}")

print()
print(f"{'image':<16} {'size':>9} {'OpenCV Canny s':>14} {'oresight edges+merging s':>25}")
for r in canny_rows:
    print(f"{r[0]:<16} {r[1]:>9} {r[2]:>14.4f} {r[3]:>25.4f}")
