#!/usr/bin/env python3
"""The tracking pipeline of `slam run`, built from OpenCV calls, on the same frames.

    python3 benches/peers/opencv_pipeline.py DATASET [--ours OUT_DIR] [--frames N]

DATASET is a TUM-format folder (rgb.txt, depth.txt, groundtruth.txt, optional camera.txt, as
`slam synth` writes) or a 7-Scenes folder (frame-XXXXXX.color.*, .depth.png, .pose.txt,
camera-intrinsics.txt). The pipeline mirrors ours step by step:

  keyframe   cv2.FAST (threshold 20, non-max suppression), the 500 strongest with depth,
             back-projected to world points
  frame      cv2.calcOpticalFlowPyrLK (21x21, 3 levels above the base, 30 iterations / 0.01 px;
             it builds its own pyramids: OpenCV 5's Python binding does not accept those of
             cv2.buildOpticalFlowPyramid) from the previous positions, started at the
             constant-velocity prediction, with a forward-backward check of 1 px;
             cv2.findHomography (RANSAC, 8 px) between keyframe and current positions;
             cv2.solvePnPRansac (3 px, seeded by the prediction) on the keyframe's 3-D points
  keyframe   when d = 0.5 |t| + 0.5 |euler| > 0.1 or fewer than 75% of the points are inliers

It prints the median and p99 time per frame of the OpenCV pipeline (single thread, image
decoding excluded) and its ATE after SE(3) alignment; with --ours (the --out folder of
`slam run` on the same dataset) also ours, from stats.csv and trajectory.txt, and the ratio.
"""
import argparse
import csv
import pathlib
import sys
import time

import cv2
import numpy as np


def read_list(path):
    rows = []
    for line in open(path):
        line = line.replace(",", " ").replace("\t", " ").strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        if len(parts) < 2:
            continue
        try:
            rows.append((float(parts[0]), parts[1:]))
        except ValueError:
            continue
    return rows


def quat_to_rot(q):
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def load_dataset(root):
    root = pathlib.Path(root)
    if (root / "rgb.txt").exists():
        rgb = read_list(root / "rgb.txt")
        depth = read_list(root / "depth.txt")
        gt = {t: np.array(list(map(float, v[:7]))) for t, v in read_list(root / "groundtruth.txt")}
        K = dict(fx=525.0, fy=525.0, cx=319.5, cy=239.5, factor=5000.0)
        cam = root / "camera.txt"
        if cam.exists():
            for line in open(cam):
                p = line.split()
                if len(p) == 2 and p[0] in ("fx", "fy", "cx", "cy", "depth_factor"):
                    K["factor" if p[0] == "depth_factor" else p[0]] = float(p[1])
        dstamps = np.array([t for t, _ in depth])
        frames = []
        for t, v in rgb:
            j = int(np.argmin(np.abs(dstamps - t)))
            d = root / depth[j][1][0] if abs(dstamps[j] - t) < 0.02 else None
            frames.append((t, root / v[0], d))
        gtt = np.array(sorted(gt))
        gt_poses = {}
        for t, _, _ in frames:
            k = int(np.argmin(np.abs(gtt - t)))
            if abs(gtt[k] - t) < 0.02:
                v = gt[gtt[k]]
                T = np.eye(4)
                T[:3, :3] = quat_to_rot(v[3:7])
                T[:3, 3] = v[:3]
                gt_poses[t] = T
        return frames, K, gt_poses
    files = sorted(root.glob("frame-*.pose.txt"))
    K = dict(fx=585.0, fy=585.0, cx=320.0, cy=240.0, factor=1000.0)
    intr = root / "camera-intrinsics.txt"
    if intr.exists():
        m = np.loadtxt(intr)
        K.update(fx=m[0, 0], fy=m[1, 1], cx=m[0, 2], cy=m[1, 2])
    frames, gt_poses = [], {}
    for i, f in enumerate(files):
        stem = f.name[: -len(".pose.txt")]
        color = next((root / f"{stem}.color.{e}" for e in ("png", "jpg") if (root / f"{stem}.color.{e}").exists()), None)
        t = i / 30.0
        frames.append((t, color, root / f"{stem}.depth.png"))
        gt_poses[t] = np.loadtxt(f)
    return frames, K, gt_poses


def euler_norm(R):
    # ZYX Euler angles, as the core's keyframe rule uses.
    pitch = np.arcsin(np.clip(-R[2, 0], -1, 1))
    roll = np.arctan2(R[2, 1], R[2, 2])
    yaw = np.arctan2(R[1, 0], R[0, 0])
    return float(np.linalg.norm([roll, pitch, yaw]))


def ate_se3(gt, est):
    """RMSE after Horn/Umeyama SE(3) alignment of est onto gt (N x 3 each)."""
    mg, me = gt.mean(0), est.mean(0)
    H = (est - me).T @ (gt - mg)
    U, _, Vt = np.linalg.svd(H)
    D = np.eye(3)
    D[2, 2] = np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ D @ U.T
    t = mg - R @ me
    err = np.linalg.norm((R @ est.T).T + t - gt, axis=1)
    return float(np.sqrt(np.mean(err ** 2)))


def run_opencv(frames, K, limit):
    cv2.setNumThreads(1)
    Kmat = np.array([[K["fx"], 0, K["cx"]], [0, K["fy"], K["cy"]], [0, 0, 1]], dtype=np.float64)
    fast = cv2.FastFeatureDetector_create(threshold=20, nonmaxSuppression=True)
    win, levels = (21, 21), 3
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01)
    poses, times, lost = {}, [], 0
    kf = None  # (world points N x 3, keyframe pixels N x 2, world_from_camera 4x4)
    prev_pyr = prev_pts = ids = None
    cfw = np.eye(4)
    vel = np.eye(4)
    for t, color, depth_path in frames[:limit]:
        gray = cv2.imread(str(color), cv2.IMREAD_GRAYSCALE)
        depth = cv2.imread(str(depth_path), cv2.IMREAD_UNCHANGED) if depth_path else None
        t0 = time.perf_counter()
        # OpenCV 5's Python binding rejects the pyramids of cv2.buildOpticalFlowPyramid as LK
        # input, so LK gets the images and builds its pyramids itself (once per call).
        pyr = gray
        pose_ok = False
        if kf is not None and prev_pts is not None and len(prev_pts) >= 15:
            pred = vel @ cfw
            rvec, _ = cv2.Rodrigues(pred[:3, :3])
            tvec = pred[:3, 3].reshape(3, 1)
            guess, _ = cv2.projectPoints(kf[0][ids], rvec, tvec, Kmat, None)
            guess = guess.reshape(-1, 1, 2).astype(np.float32)
            nxt, st, _ = cv2.calcOpticalFlowPyrLK(prev_pyr, pyr, prev_pts, guess.copy(), winSize=win,
                                                  maxLevel=levels, criteria=crit,
                                                  flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
            back, st2, _ = cv2.calcOpticalFlowPyrLK(pyr, prev_pyr, nxt, prev_pts.copy(), winSize=win,
                                                    maxLevel=levels, criteria=crit,
                                                    flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
            good = (st.reshape(-1) == 1) & (st2.reshape(-1) == 1) & (
                np.linalg.norm((back - prev_pts).reshape(-1, 2), axis=1) <= 1.0)
            ids_g, cur = ids[good], nxt.reshape(-1, 2)[good]
            if len(cur) >= 15:
                H, hm = cv2.findHomography(kf[1][ids_g], cur, cv2.RANSAC, 8.0)
                if hm is not None:
                    hm = hm.reshape(-1).astype(bool)
                    ids_g, cur = ids_g[hm], cur[hm]
            if len(cur) >= 15:
                okp, rvec, tvec, inl = cv2.solvePnPRansac(
                    kf[0][ids_g].astype(np.float64), cur.astype(np.float64), Kmat, None,
                    rvec.copy(), tvec.copy(), useExtrinsicGuess=True, iterationsCount=100,
                    reprojectionError=3.0, confidence=0.99)
                if okp and inl is not None and len(inl) >= 15:
                    inl = inl.reshape(-1)
                    R, _ = cv2.Rodrigues(rvec)
                    new = np.eye(4)
                    new[:3, :3], new[:3, 3] = R, tvec.reshape(3)
                    vel = new @ np.linalg.inv(cfw)
                    cfw = new
                    pose_ok = True
                    ids, prev_pts = ids_g[inl], cur[inl].reshape(-1, 1, 2).astype(np.float32)
                    rel = cfw @ kf[2]
                    d = 0.5 * np.linalg.norm(rel[:3, 3]) + 0.5 * euler_norm(rel[:3, :3])
                    need_kf = d > 0.1 or len(inl) < 0.75 * len(kf[0])
                else:
                    need_kf = False
            if not pose_ok:
                lost += 1
        else:
            need_kf = True
        if (kf is None or (pose_ok and need_kf)) and depth is not None:
            kps = sorted(fast.detect(gray), key=lambda k: -k.response)
            pts, world = [], []
            wfc = np.linalg.inv(cfw)
            for k in kps:
                x, y = k.pt
                z = depth[int(round(y)), int(round(x))] / K["factor"]
                if not (0.1 <= z <= 8.0):
                    continue
                pc = np.array([(x - K["cx"]) * z / K["fx"], (y - K["cy"]) * z / K["fy"], z, 1.0])
                world.append((wfc @ pc)[:3])
                pts.append((x, y))
                if len(pts) == 500:
                    break
            if len(pts) >= 15:
                kf = (np.array(world), np.array(pts, dtype=np.float32), wfc)
                ids = np.arange(len(pts))
                prev_pts = kf[1].reshape(-1, 1, 2).copy()
                pose_ok = True
        times.append(time.perf_counter() - t0)
        prev_pyr = pyr
        if pose_ok:
            poses[t] = np.linalg.inv(cfw)
    return poses, np.array(times), lost


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dataset")
    ap.add_argument("--ours", help="the --out folder of `slam run` on the same dataset")
    ap.add_argument("--frames", type=int, default=10 ** 9)
    args = ap.parse_args()
    frames, K, gt = load_dataset(args.dataset)
    poses, times, lost = run_opencv(frames, K, args.frames)
    common = [t for t in poses if t in gt]
    ate = ate_se3(np.array([gt[t][:3, 3] for t in common]), np.array([poses[t][:3, 3] for t in common]))
    med, p99 = np.median(times) * 1e3, np.percentile(times, 99) * 1e3
    print(f"{args.dataset}: {min(len(frames), args.frames)} frames")
    print(f"OpenCV pipeline  median {med:7.2f} ms  p99 {p99:7.2f} ms  lost {lost}  ATE rmse {ate:.4f} m")
    if args.ours:
        out = pathlib.Path(args.ours)
        rows = list(csv.DictReader(open(out / "stats.csv")))
        ours_t = np.array([float(r["total_ms"]) for r in rows])
        est = {}
        for line in open(out / "trajectory.txt"):
            p = line.split()
            if len(p) == 8 and not line.startswith("#"):
                est[float(p[0])] = np.array(list(map(float, p[1:4])))
        gtt = np.array(sorted(gt))
        pairs = []
        for t, v in est.items():
            k = int(np.argmin(np.abs(gtt - t)))
            if abs(gtt[k] - t) < 0.02:
                pairs.append((gt[gtt[k]][:3, 3], v))
        ate_ours = ate_se3(np.array([a for a, _ in pairs]), np.array([b for _, b in pairs]))
        om = np.median(ours_t)
        print(f"ours (slam run)  median {om:7.2f} ms  p99 {np.percentile(ours_t, 99):7.2f} ms  "
              f"lost {sum(r['state'] == 'Lost' for r in rows)}  ATE rmse {ate_ours:.4f} m")
        print(f"time ratio ours/OpenCV {om / med:.2f}")


if __name__ == "__main__":
    sys.exit(main())
