"""Cross-check of oresight's calibration against OpenCV on the same
calibration recordings: findCirclesGrid + calibrateCamera (RGB intrinsics),
the same ToF 3D circle centres (board plane x pixel rays from a lens that
calibrateCamera fits to the cloud, written here with numpy), and solvePnP SQPNP + LM refinement over all views. Both results are
scored by `oresight evaluate --calibration-truth` against the recording's
true rig, so the figures are directly comparable.

Usage: calib.py OREBIN RECORDING [RECORDING ...]
"""
import json
import os
import subprocess
import sys
import tempfile
import time
import tomllib

import cv2
import numpy as np


def load_recording(rec):
    with open(os.path.join(rec, "recording.toml"), "rb") as f:
        meta = tomllib.load(f)
    frames = []
    with open(os.path.join(rec, "frames.csv")) as f:
        next(f)
        for line in f:
            frames.append(int(line.split(",")[0]))
    return meta, frames


def tof_cloud(path, meta):
    raw = cv2.imread(path, cv2.IMREAD_UNCHANGED)  # B, G, R, A = C, B, A, Y
    a, b, c, y = raw[:, :, 2], raw[:, :, 1], raw[:, :, 0], raw[:, :, 3]
    s, o = meta["tof"]["scale_mm"], meta["tof"]["offset_mm"]
    valid = c != meta["tof"]["invalid_raw"]
    pts = np.stack([a * s[0] + o[0], b * s[1] + o[1], c * s[2] + o[2]], axis=-1) / 1000.0
    return pts, valid, y.astype(np.float64)


def detector(min_area):
    p = cv2.SimpleBlobDetector_Params()
    p.minArea = min_area
    p.minDistBetweenBlobs = 1.0
    return cv2.SimpleBlobDetector_create(p)


def find(gray, board, min_area):
    flags = cv2.CALIB_CB_SYMMETRIC_GRID if board["kind"] == "circles" else cv2.CALIB_CB_ASYMMETRIC_GRID
    ok, c = cv2.findCirclesGrid(gray, (board["cols"], board["rows"]), flags=flags, blobDetector=detector(min_area))
    return c.reshape(-1, 2) if ok else None


def object_points(board):
    s = board["spacing_mm"] / 1000.0
    pts = []
    for i in range(board["rows"]):
        for j in range(board["cols"]):
            x = j if board["kind"] == "circles" else 2 * j + i % 2
            pts.append((x * s, i * s, 0.0))
    return np.array(pts, np.float64)


def tof_centres(pts, valid, centres, board):
    """Board plane (least squares, two rounds of outlier rejection) hit by
    the pinhole rays through the detected centres."""
    h, w = valid.shape
    v, u = np.nonzero(valid)
    q = pts[valid]
    fx, cx = np.polyfit(q[:, 0] / q[:, 2], u, 1)
    fy, cy = np.polyfit(q[:, 1] / q[:, 2], v, 1)
    step = np.median(np.linalg.norm(np.diff(centres.reshape(board["rows"], board["cols"], 2), axis=1), axis=2))
    if board["kind"] == "acircles":
        step /= np.sqrt(2.0)
    hull = cv2.convexHull(centres.astype(np.float32))
    mask = np.zeros((h, w), np.uint8)
    cen = hull.reshape(-1, 2).mean(axis=0)
    grown = cen + (hull.reshape(-1, 2) - cen) * 1.25
    cv2.fillConvexPoly(mask, grown.astype(np.int32), 1)
    r = board["diameter_mm"] / 2 / board["spacing_mm"] * step + 1.0
    for c in centres:
        cv2.circle(mask, (int(round(c[0])), int(round(c[1]))), int(np.ceil(r)), 0, -1)
    sel = (mask > 0) & valid
    p = pts[sel]
    keep = np.ones(len(p), bool)
    for _ in range(3):
        m = p[keep].mean(axis=0)
        _, _, vt = np.linalg.svd(p[keep] - m)
        n = vt[2]
        d = (p - m) @ n
        keep = np.abs(d) < max(3 * np.std(d[keep]), 0.003)
    rays = tof_rays(q, u, v, fx, fy, cx, cy, w, h, centres)
    t = (m @ n) / (rays @ n)
    return rays * t[:, None]


def tof_rays(q, u, v, fx, fy, cx, cy, w, h, centres):
    """The ToF lens as OpenCV fits one: calibrateCamera on the cloud's own
    points (every 7th, in the camera frame, so the pose is the identity)
    against their pixels, from the pinhole guess; then undistortPoints."""
    sel = slice(None, None, 7)
    obj = q[sel].astype(np.float32)
    img = np.stack([u[sel], v[sel]], axis=1).astype(np.float32)
    K0 = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]], np.float64)
    _, K, dist, _, _ = cv2.calibrateCamera([obj], [img], (w, h), K0, None, flags=cv2.CALIB_USE_INTRINSIC_GUESS)
    n = cv2.undistortPoints(centres.reshape(-1, 1, 2).astype(np.float64), K, dist).reshape(-1, 2)
    return np.concatenate([n, np.ones((len(n), 1))], axis=1)


def opencv_calibration(rec, fix_k3):
    meta, frames = load_recording(rec)
    board = meta["board"]
    obj = object_points(board)
    size = (meta["rgb"]["width"], meta["rgb"]["height"])
    t0 = time.time()
    obj_l, img_l, tof_l = [], [], []
    found_rgb = found_tof = 0
    for i in frames:
        rgb = cv2.imread(os.path.join(rec, "rgb", f"{i:06d}.png"), cv2.IMREAD_GRAYSCALE)
        c = find(rgb, board, 10)
        pts, valid, y = tof_cloud(os.path.join(rec, "tof", f"{i:06d}.png"), meta)
        yi = np.clip(y / max(np.percentile(y, 99.5), 1) * 255, 0, 255).astype(np.uint8)
        # Dropouts (no depth, reported dark) filled from their neighbours,
        # as oresight does; the default blob detector then needs 3 px.
        med = cv2.medianBlur(yi, 3)
        yi[~valid] = med[~valid]
        ct = find(yi, board, 3)
        found_rgb += c is not None
        found_tof += ct is not None
        if c is None:
            continue
        obj_l.append(obj.astype(np.float32))
        img_l.append(c.astype(np.float32))
        tof_l.append(tof_centres(pts, valid, ct.astype(np.float64), board) if ct is not None else None)
    detect_s = time.time() - t0
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    rms, K, dist, _, _ = cv2.calibrateCamera(obj_l, img_l, size, None, None, flags=flags)
    dist = dist.ravel()[:5]
    # Stack ToF-RGB correspondences; a symmetric grid may be ordered the
    # other way round in one camera: keep the order that fits a rig near
    # identity best (the cameras are centimetres and a degree apart).
    W, M = [], []
    for img, tof in zip(img_l, tof_l):
        if tof is None:
            continue
        best = None
        for order in (tof, tof[::-1]):
            proj, _ = cv2.projectPoints(order, np.zeros(3), np.zeros(3), K, dist)
            e = np.linalg.norm(proj.reshape(-1, 2) - img, axis=1).mean()
            if best is None or e < best[0]:
                best = (e, order)
        W.append(best[1])
        M.append(img.astype(np.float64))
    if not W:
        return None
    W, M = np.concatenate(W), np.concatenate(M)
    ok, rvec, tvec = cv2.solvePnP(W, M, K, dist, flags=cv2.SOLVEPNP_SQPNP)
    rvec, tvec = cv2.solvePnPRefineLM(W, M, K, dist, rvec, tvec)
    total_s = time.time() - t0
    R, _ = cv2.Rodrigues(rvec)
    return {
        "K": K, "dist": dist, "R": R, "t_mm": tvec.ravel() * 1000.0, "size": size, "rms": rms,
        "found": (found_rgb, found_tof, len(frames)), "detect_s": detect_s, "total_s": total_s,
    }


def write_toml(path, c):
    m = lambda a: "[" + ", ".join("[" + ", ".join(repr(float(x)) for x in r) + "]" for r in a) + "]"
    v = lambda a: "[" + ", ".join(repr(float(x)) for x in a) + "]"
    with open(path, "w") as f:
        f.write(f"K = {m(c['K'])}\ndist = {v(c['dist'])}\nR = {m(c['R'])}\nt_mm = {v(c['t_mm'])}\n")
        f.write(f"image_size = [{c['size'][0]}, {c['size'][1]}]\n")


def score(bin, rec, cal, work):
    out = os.path.join(work, "score.json")
    subprocess.run([bin, "evaluate", "--calibration-truth", os.path.join(rec, "truth", "calibration.toml"),
                    "--calibration", cal, "--json", out], check=True, capture_output=True)
    with open(out) as f:
        return json.load(f)


def row(name, s, found, t):
    mis = " / ".join(f"{px:.3f}" for _, px in s["misalignment_rms_px"])
    return (f"| {name} | {found} | {s['rotation_err_deg']:.4f} | {s['translation_err_mm']:.2f} | "
            f"{max(s['fx_rel_err'], s['fy_rel_err']) * 100:.3f}% | {s['principal_point_err_px']:.2f} | {mis} | {t:.2f} |")


def main():
    bin, recs = sys.argv[1], sys.argv[2:]
    print("| method | views found (RGB/ToF of N) | rotation err (deg) | translation err (mm) | focal err | principal point err (px) | misalignment 3 / 4.5 / 6 m (px) | time (s) |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as work:
        for rec in recs:
            print(f"| **{os.path.basename(rec.rstrip('/'))}** | | | | | | | |")
            for k3 in ("auto", "fixed", "estimated"):
                cal = os.path.join(work, "o.toml")
                js = os.path.join(work, "o.json")
                t0 = time.time()
                subprocess.run([bin, "calibrate", rec, "--out", cal, "--json", js, "--k3", k3], check=True, capture_output=True)
                t = time.time() - t0
                with open(js) as f:
                    j = json.load(f)
                found = f"{j['views_rgb']}/{j['views_tof']} of {j['views']}"
                print(row(f"oresight, k3 {k3}", score(bin, rec, cal, work), found, t), flush=True)
            for fix in (True, False):
                c = opencv_calibration(rec, fix)
                if c is None:
                    print(f"| OpenCV, k3 {'fixed' if fix else 'estimated'} | no view with the board in the ToF image | | | | | | |", flush=True)
                    continue
                cal = os.path.join(work, "cv.toml")
                write_toml(cal, c)
                found = f"{c['found'][0]}/{c['found'][1]} of {c['found'][2]}"
                name = f"OpenCV, k3 {'fixed' if fix else 'estimated'} (RMS {c['rms']:.3f})"
                print(row(name, score(bin, rec, cal, work), found, c["total_s"]), flush=True)


if __name__ == "__main__":
    main()
