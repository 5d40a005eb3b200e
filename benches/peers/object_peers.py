#!/usr/bin/env python3
"""Object tracking peers of `slam track-object`, on the same frames and with the same metrics.

    cargo build --release -p platform --bin slam
    PYTHONPATH=/path/to/opencv-contrib python3 benches/peers/object_peers.py \
        [--seq ../shared/data/tinytlp_carchase2] [--frames N] [--block DIR]

Box tracking (OpenCV contrib's CSRT and KCF, `opencv-contrib-python-headless`): each tracker is
started on the first ground-truth box of an OTB/TLP folder (img/ + groundtruth_rect.txt, rows
`x,y,w,h` or TLP's `frame,x,y,w,h,lost`) and updated on every later frame, colour frames as
OpenCV reads them. Time is that of init/update alone (decoding excluded), one thread. A frame
the tracker reports as failed counts as lost (infinite centre error, overlap 0). Then the same
run calls `slam track-object --json` on the folder, so that the figures are side by side:

- precision at 20 px: share of frames whose box centre is within 20 px of the ground truth's;
- success AUC: mean over IoU thresholds 0, 0.05, ..., 1 of the share of frames with IoU above;
- ms per frame (median, p99), and re-detections (ours; the OpenCV trackers have none).

With --block DIR (a `slam synth --preset block` folder), also the Nantong study's matching
accuracy on it: SIFT keypoints, and Harris corners described by SIFT, matched between frame 1
and frame k (k = 2 ... N; brute force, Lowe's ratio 0.8 as in the study's peers); a match is
right when the frame-k keypoint lies within 1 px of where the frame-1 keypoint's point of the
block truly is in frame k (from block_poses.txt and camera.txt, ray cast onto the block). The
share of right matches over all pairs is printed beside ours from `slam track-object` run on
the same folder (`--corners-out`, the tracked corners of frame 1 followed through the video).
"""
import argparse
import json
import pathlib
import re
import subprocess
import sys
import tempfile
import time

import cv2
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]


def read_rects(path):
    """Rows `x,y,w,h` or `frame,x,y,w,h,lost`; None for NaN, zero size or lost."""
    out = []
    for n, line in enumerate(pathlib.Path(path).read_text().splitlines(), 1):
        f = [t for t in re.split(r"[,\s]+", line.strip()) if t]
        if not f:
            continue
        if len(f) == 6:
            x, y, w, h, lost = float(f[1]), float(f[2]), float(f[3]), float(f[4]), f[5] == "1"
        elif len(f) == 4:
            x, y, w, h = map(float, f)
            lost = False
        else:
            sys.exit(f"{path}:{n}: expected x,y,w,h or frame,x,y,w,h,lost, found {line!r}")
        bad = lost or any(np.isnan(v) for v in (x, y, w, h)) or w <= 0 or h <= 0
        out.append(None if bad else (x, y, w, h))
    return out


def iou(a, b):
    ix = max(0.0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = a[2] * a[3] + b[2] * b[3] - inter
    return inter / union if union > 0 else 0.0


def otb_metrics(boxes, gt):
    errs, ious = [], []
    for b, g in zip(boxes, gt):
        if g is None:
            continue
        if b is None:
            errs.append(float("inf"))
            ious.append(0.0)
            continue
        cb = (b[0] + b[2] / 2, b[1] + b[3] / 2)
        cg = (g[0] + g[2] / 2, g[1] + g[3] / 2)
        errs.append(float(np.hypot(cb[0] - cg[0], cb[1] - cg[1])))
        ious.append(iou(b, g))
    n = len(ious)
    prec = sum(e <= 20.0 for e in errs) / n
    auc = sum(sum(v > k * 0.05 for v in ious) / n for k in range(21)) / 21
    return {"precision_20px": prec, "success_auc": auc, "mean_iou": float(np.mean(ious))}


def quantile(v, p):
    v = sorted(v)
    k = max(1, int(np.ceil(p * len(v))))
    return v[min(k, len(v)) - 1]


def frames_of(seq):
    img = pathlib.Path(seq) / "img"
    files = sorted(p for p in img.iterdir() if p.suffix.lower() in (".jpg", ".jpeg", ".png"))
    if not files:
        sys.exit(f"{img}: no frames")
    return files


def make_tracker(name):
    for mod in (cv2, getattr(cv2, "legacy", None)):
        f = getattr(mod, f"Tracker{name}_create", None) if mod is not None else None
        if f is not None:
            return f()
    sys.exit(
        f"cv2 {cv2.__version__} has no Tracker{name}_create: install opencv-contrib-python-headless "
        "(e.g. pip install --target DIR opencv-contrib-python-headless, then PYTHONPATH=DIR)"
    )


def run_opencv(name, files, gt, n):
    images = [cv2.imread(str(p), cv2.IMREAD_COLOR) for p in files[:n]]
    tr = make_tracker(name)
    init = tuple(int(round(v)) for v in gt[0])
    boxes, ms = [], []
    t = time.perf_counter()
    tr.init(images[0], init)
    ms.append((time.perf_counter() - t) * 1000)
    boxes.append(tuple(map(float, gt[0])))
    for im in images[1:]:
        t = time.perf_counter()
        ok, b = tr.update(im)
        ms.append((time.perf_counter() - t) * 1000)
        boxes.append(tuple(map(float, b)) if ok and b[2] > 0 and b[3] > 0 else None)
    m = otb_metrics(boxes, gt[: len(boxes)])
    m.update(
        {
            "ms_median": float(np.median(ms)),
            "ms_p99": float(quantile(ms, 0.99)),
            "ms_mean": float(np.mean(ms)),
            "lost_frames": sum(b is None for b in boxes),
            "redetections": None,
        }
    )
    return m


def run_ours(slam, seq, n, extra):
    with tempfile.TemporaryDirectory() as d:
        cmd = [str(slam), "track-object", str(seq), "--out", str(pathlib.Path(d) / "boxes.txt"), "--json"]
        if n:
            cmd += ["--frames", str(n)]
        cmd += extra
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            sys.exit(f"{' '.join(cmd)} failed:\n{r.stderr}")
        j = json.loads(r.stdout)
    m = j["metrics"] or {}
    return {
        "precision_20px": m.get("precision_20px"),
        "success_auc": m.get("success_auc"),
        "mean_iou": m.get("mean_iou"),
        "ms_median": j["ms_per_frame"]["median"],
        "ms_p99": j["ms_per_frame"]["p99"],
        "ms_mean": j["ms_per_frame"]["mean"],
        "lost_frames": j["lost_frames"],
        "redetections": j["redetections"],
    }


def fmt(v, d=3):
    return "-" if v is None else (f"{v:.{d}f}" if isinstance(v, float) else str(v))


def print_table(title, rows):
    print(title)
    print(f"  {'tracker':22} {'prec@20':>8} {'AUC':>7} {'mIoU':>7} {'ms med':>8} {'ms p99':>8} {'lost':>5} {'redet':>6}")
    for name, m in rows:
        print(
            f"  {name:22} {fmt(m['precision_20px']):>8} {fmt(m['success_auc']):>7} {fmt(m['mean_iou']):>7} "
            f"{fmt(m['ms_median'], 2):>8} {fmt(m['ms_p99'], 2):>8} {fmt(m['lost_frames']):>5} {fmt(m['redetections']):>6}"
        )


# --- Synthetic block: matching accuracy ---------------------------------------------------------


def read_block(d):
    d = pathlib.Path(d)
    cam = {}
    for line in (d / "camera.txt").read_text().splitlines():
        if "=" in line and not line.startswith("#"):
            k, v = line.split("=", 1)
            cam[k.strip()] = v.strip()
    K = (float(cam["fx"]), float(cam["fy"]), float(cam["cx"]), float(cam["cy"]))
    size = np.array([float(v) for v in cam["block_size_m"].split()])
    poses = []
    for line in (d / "block_poses.txt").read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        f = [float(v) for v in line.split()]
        # frame tx ty tz qx qy qz qw: camera_from_block
        t = np.array(f[1:4])
        qx, qy, qz, qw = f[4:8]
        R = np.array(
            [
                [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
                [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
                [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)],
            ]
        )
        poses.append((R, t))
    return K, size, poses


def ray_block(K, size, pose, px):
    """Block coordinates of pixel px's nearest hit on the block, or None."""
    fx, fy, cx, cy = K
    R, t = pose
    d_cam = np.array([(px[0] - cx) / fx, (px[1] - cy) / fy, 1.0])
    o = -R.T @ t
    d = R.T @ d_cam
    t0, t1 = 0.0, np.inf
    for k in range(3):
        h = size[k] / 2
        if abs(d[k]) < 1e-12:
            if abs(o[k]) > h:
                return None
            continue
        a, b = (-h - o[k]) / d[k], (h - o[k]) / d[k]
        t0, t1 = max(t0, min(a, b)), min(t1, max(a, b))
        if t0 > t1:
            return None
    return o + d * t0 if t0 > 0 else None


def project(K, pose, p):
    fx, fy, cx, cy = K
    R, t = pose
    q = R @ p + t
    return np.array([fx * q[0] / q[2] + cx, fy * q[1] / q[2] + cy])


def visible(K, size, pose, p, px):
    """The point p (block coords) is what pixel px sees (not hidden by the block itself)."""
    hit = ray_block(K, size, pose, px)
    return hit is not None and np.linalg.norm(hit - p) < 1e-3


def matching_accuracy(block, n, method, occluded):
    K, size, poses = read_block(block)
    files = frames_of(block)[:n]
    g1 = cv2.imread(str(files[0]), cv2.IMREAD_GRAYSCALE)
    sift = cv2.SIFT_create()
    if method == "sift":
        kp1, d1 = sift.detectAndCompute(g1, None)
    else:
        pts = cv2.goodFeaturesToTrack(g1, 500, 0.01, 5, useHarrisDetector=True, k=0.04)
        kp1 = [cv2.KeyPoint(float(x), float(y), 7) for [[x, y]] in pts]
        kp1, d1 = sift.compute(g1, kp1)
    # Frame-1 keypoints on the block, with their block coordinates.
    on = [(i, ray_block(K, size, poses[0], k.pt)) for i, k in enumerate(kp1)]
    on = {i: p for i, p in on if p is not None}
    bf = cv2.BFMatcher(cv2.NORM_L2)
    right = total = 0
    ms = []
    for k in range(1, len(files)):
        g = cv2.imread(str(files[k]), cv2.IMREAD_GRAYSCALE)
        t = time.perf_counter()
        if method == "sift":
            kp, d = sift.detectAndCompute(g, None)
        else:
            pts = cv2.goodFeaturesToTrack(g, 500, 0.01, 5, useHarrisDetector=True, k=0.04)
            kp = [cv2.KeyPoint(float(x), float(y), 7) for [[x, y]] in pts] if pts is not None else []
            kp, d = sift.compute(g, kp)
        if d is None or len(kp) < 2:
            ms.append((time.perf_counter() - t) * 1000)
            continue
        pairs = bf.knnMatch(d1, d, k=2)
        ms.append((time.perf_counter() - t) * 1000)
        for m in pairs:
            if len(m) < 2 or m[0].distance > 0.8 * m[1].distance:
                continue
            i, j = m[0].queryIdx, m[0].trainIdx
            if i not in on:
                continue
            truth = project(K, poses[k], on[i])
            if not visible(K, size, poses[k], on[i], truth) or occluded(k, truth):
                continue
            total += 1
            right += np.linalg.norm(np.array(kp[j].pt) - truth) <= 1.0
    return right, total, float(np.median(ms)) if ms else 0.0


def occluder_test(block):
    """occluded(k, px): whether the occluder covers pixel px in frame k (occluder.txt)."""
    path = pathlib.Path(block) / "occluder_rect.txt"
    rects = read_rects(path) if path.exists() else []

    def occluded(k, px):
        if k >= len(rects) or rects[k] is None:
            return False
        x, y, w, h = rects[k]
        return x - 2 <= px[0] <= x + w + 2 and y - 2 <= px[1] <= y + h + 2

    return occluded


def ours_matching(args, block, n, window, occluded, refine="junction"):
    """Our corners of frame 1 followed to frame k: the share within 1 px of the truth, and
    the pose error against the truth (camera_from_object vs T_k T_1^-1)."""
    K, size, poses = read_block(block)
    with tempfile.TemporaryDirectory() as d:
        corners = pathlib.Path(d) / "corners.txt"
        posef = pathlib.Path(d) / "poses.txt"
        fx, fy, cx, cy = K
        extra = args.ours_args.split() + ["--window", str(window), "--refine", refine, "--corners-out", str(corners),
                 "--camera", f"{fx},{fy},{cx},{cy}", "--poses-out", str(posef)]
        m = run_ours(args.slam, block, n, extra)
        rows = [l.split() for l in corners.read_text().splitlines() if not l.startswith("#")]
        est = [l.split() for l in posef.read_text().splitlines() if not l.startswith("#")]
    first = {}
    by_frame = {}
    for f, i, x, y in rows:
        f, i, x, y = int(f), int(i), float(x), float(y)
        by_frame.setdefault(f, []).append((i, x, y))
        if f == 1:
            p = ray_block(K, size, poses[0], (x, y))
            if p is not None:
                first[i] = p
    right = total = 0
    for f in range(2, n + 1):
        for i, x, y in by_frame.get(f, []):
            if i not in first:
                continue
            truth = project(K, poses[f - 1], first[i])
            if not visible(K, size, poses[f - 1], first[i], truth) or occluded(f - 1, truth):
                continue
            total += 1
            right += np.hypot(x - truth[0], y - truth[1]) <= 1.0
    # Pose error: the estimate maps object (= frame-1 camera) points into camera k.
    R1, t1 = poses[0]
    terr, rerr, inl, trusted = [], [], [], []
    for r in est:
        f = int(r[0])
        t = np.array([float(v) for v in r[1:4]])
        qx, qy, qz, qw = (float(v) for v in r[4:8])
        R = np.array(
            [
                [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
                [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
                [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)],
            ]
        )
        Rk, tk = poses[f - 1]
        # Truth camera_k_from_camera_1 = T_k T_1^-1.
        Rt = Rk @ R1.T
        tt = tk - Rt @ t1
        # Error of the block's pose: compare where each maps the block centre (frame-1 camera
        # coordinates t1) and the rotations.
        c_est = R @ t1 + t
        c_true = Rt @ t1 + tt
        terr.append(np.linalg.norm(c_est - c_true) * 100)
        dR = R @ Rt.T
        rerr.append(np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1))))
        inl.append(int(r[8]))
        trusted.append(len(r) < 14 or r[13] == "trusted")
    good = [i for i, t in enumerate(trusted) if t]
    pose = {
        "frames": len(est),
        "t_cm_median": float(np.median(terr)) if terr else None,
        "t_cm_max": float(np.max(terr)) if terr else None,
        "r_deg_median": float(np.median(rerr)) if rerr else None,
        "r_deg_max": float(np.max(rerr)) if rerr else None,
        "inliers_median": float(np.median(inl)) if inl else None,
        "inliers_min": int(np.min(inl)) if inl else None,
        "trusted": len(good),
        "trusted_t_cm_max": float(max(terr[i] for i in good)) if good else None,
        "trusted_r_deg_max": float(max(rerr[i] for i in good)) if good else None,
    }
    return right, total, m, pose


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seq", default=str(ROOT.parent / "shared" / "data" / "tinytlp_carchase2"))
    ap.add_argument("--frames", type=int, default=0, help="at most this many frames (0: all)")
    ap.add_argument("--slam", default=str(ROOT / "target" / "release" / "slam"))
    ap.add_argument("--block", help="a `slam synth --preset block` folder: matching accuracy")
    ap.add_argument("--skip-trackers", action="store_true")
    ap.add_argument("--ours-args", default="", help="extra arguments of slam track-object (space separated)")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    print(f"OpenCV {cv2.__version__}, one thread")
    if not args.skip_trackers:
        files = frames_of(args.seq)
        gt = read_rects(pathlib.Path(args.seq) / "groundtruth_rect.txt")
        n = min(len(files), len(gt), args.frames or len(files))
        rows = [
            ("ours (slam track-object)", run_ours(args.slam, args.seq, n, args.ours_args.split())),
            ("OpenCV CSRT", run_opencv("CSRT", files, gt, n)),
            ("OpenCV KCF", run_opencv("KCF", files, gt, n)),
        ]
        print_table(f"{args.seq}: {n} frames", rows)
    if args.block:
        n = args.frames or len(frames_of(args.block))
        occ = occluder_test(args.block)
        print(f"{args.block}: matching accuracy over pairs (1, k), k = 2..{n}, within 1 px")
        for window, refine in ((11, "junction"), (11, "response"), (0, "junction")):
            right, total, m, pose = ours_matching(args, args.block, n, window, occ, refine)
            share = right / total if total else float("nan")
            name = f"ours {window} {refine}" if window else "ours, no re-purify"
            print(f"  {name:18} {right:7d} of {total:7d} right = {share:.4f}   {m['ms_median']:.2f} ms/frame median "
                  f"(p99 {m['ms_p99']:.2f}); box prec@20 {fmt(m['precision_20px'])} AUC {fmt(m['success_auc'])}, lost {m['lost_frames']}, redet {m['redetections']}")
            print(f"  {'':18} pose (PnP from depth) in {pose['frames']} frames: centre error median {fmt(pose['t_cm_median'], 2)} cm "
                  f"(max {fmt(pose['t_cm_max'], 2)}), rotation median {fmt(pose['r_deg_median'], 2)} deg (max {fmt(pose['r_deg_max'], 2)}), "
                  f"inliers median {fmt(pose['inliers_median'], 0)} (min {pose['inliers_min']}); trusted {pose['trusted']}, "
                  f"their max {fmt(pose['trusted_t_cm_max'], 2)} cm, {fmt(pose['trusted_r_deg_max'], 2)} deg")
        for method in ("sift", "harris-sift"):
            right, total, ms = matching_accuracy(args.block, n, method, occ)
            share = right / total if total else float("nan")
            print(f"  {method:18} {right:7d} of {total:7d} right = {share:.4f}   {ms:.2f} ms/frame (detect+describe+match)")


if __name__ == "__main__":
    main()
