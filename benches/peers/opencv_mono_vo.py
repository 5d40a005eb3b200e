#!/usr/bin/env python3
"""Monocular visual odometry on a KITTI odometry folder, built from OpenCV calls: the classic
mono-vo pipeline (Avi Singh's), a peer for monocular tracking.

    python3 benches/peers/opencv_mono_vo.py SEQ OUT [--scale unit|groundtruth]
        [--min-features 2000] [--frames N] [--poses FILE] [--slam BIN]

SEQ is a KITTI odometry sequence folder, as ../shared/data/kitti07: image_0/*.png (or image_2/,
read as grey), times.txt, calib.txt (fx, cx, fy, cy from the P0 row, P2 for image_2) and, for the
ground truth, poses.txt (KITTI 3x4 camera-to-world rows, one a frame; --poses FILE when it lives
elsewhere, as poses/NN.txt of the official download) or groundtruth.txt (TUM format). For each
pair of frames (k-1, k), single-threaded:

  features   cv2.FastFeatureDetector (threshold 20, non-max suppression) on frame k-1 whenever
             fewer than --min-features points are still tracked
  flow       cv2.calcOpticalFlowPyrLK k-1 -> k (21x21, 3 levels, 30 iterations / 0.01 px), the
             points with status 1 kept (they are the tracked points of the next pair)
  geometry   cv2.findEssentialMat (RANSAC, prob 0.999, 1 px) and cv2.recoverPose, which give the
             motion of points from camera k-1 to camera k, x_k = R x_k-1 + t with |t| = 1
  chain      camera k in camera k-1 is (R^T, -R^T t), composed on the right of the camera-to-
             world pose: t_total += s R_total (-R^T t), R_total = R_total R^T. (Avi Singh's code
             passes the points in the other order, so that its (R, t) already is this increment,
             but writes R_total = R R_total, which agrees only while the rotations commute.)

The step length s is 1 with --scale unit (an honest monocular system: the Sim(3) alignment of the
evaluation finds one overall scale), or the distance between the two ground-truth positions with
--scale groundtruth (an upper bound no real system reaches). A pair whose essential matrix fails
holds the pose.

Writes the trajectory to OUT in TUM format (`t tx ty tz qx qy qz qw`, camera-to-world, stamps from
times.txt); when SEQ has poses but no groundtruth.txt, also the ground truth in TUM format, to
OUT with its suffix replaced by .gt.txt. Prints the number of frames, the median and mean time per
frame pair in ms (perf_counter around the work above, image reading excluded), then the ATE rmse
after Sim(3) alignment from `slam eval --scale GT OUT` (--slam, default target/release/slam), or
that command to run when the binary is absent.
"""
import argparse
import json
import pathlib
import subprocess
import sys
import time

import cv2
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]


def rot_to_quat(R):
    """(x, y, z, w) of a rotation matrix, w >= 0."""
    tr = np.trace(R)
    if tr > 0:
        s = 2 * np.sqrt(tr + 1)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, s / 4]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2 * np.sqrt(1 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0, 0.0, 0.0, (R[k, j] - R[j, k]) / s]
        q[i], q[j], q[k] = s / 4, (R[j, i] + R[i, j]) / s, (R[k, i] + R[i, k]) / s
    q = np.array(q)
    return q if q[3] >= 0 else -q


def write_tum(path, stamps, rotations, positions):
    with open(path, "w") as f:
        for t, R, p in zip(stamps, rotations, positions):
            q = rot_to_quat(R)
            f.write(f"{t:.6f} {p[0]:.9f} {p[1]:.9f} {p[2]:.9f} {q[0]:.9f} {q[1]:.9f} {q[2]:.9f} {q[3]:.9f}\n")


def load_sequence(seq):
    """Image paths, stamps and the 3x3 intrinsic matrix of a KITTI odometry folder."""
    for cam in ("image_0", "image_2"):
        images = sorted((seq / cam).glob("*.png"))
        if images:
            break
    else:
        sys.exit(f"{seq}: no image_0/*.png or image_2/*.png")
    stamps = np.loadtxt(seq / "times.txt", ndmin=1)
    if len(stamps) != len(images):
        sys.exit(f"{seq}: {len(images)} images in {cam}/ but {len(stamps)} stamps in times.txt")
    row = "P0:" if cam == "image_0" else "P2:"
    P = next((line.split()[1:] for line in open(seq / "calib.txt") if line.startswith(row)), None)
    if P is None:
        sys.exit(f"{seq}/calib.txt: no {row} row")
    P = list(map(float, P))
    K = np.array([[P[0], 0, P[2]], [0, P[5], P[6]], [0, 0, 1]])
    return images, stamps, K


def load_kitti_poses(path, n):
    """The first n camera-to-world poses (n x 3 x 4) of a KITTI poses file."""
    m = np.loadtxt(path, ndmin=2).reshape(-1, 3, 4)
    if len(m) < n:
        sys.exit(f"{path}: {len(m)} poses for {n} frames")
    return m[:n]


def ground_truth_positions(seq, poses, stamps):
    """Camera positions a frame from the KITTI poses, else from groundtruth.txt (associated by
    stamp, 0.02 s), else None."""
    if poses.exists():
        return load_kitti_poses(poses, len(stamps))[:, :, 3]
    tum = seq / "groundtruth.txt"
    if not tum.exists():
        return None
    g = np.loadtxt(tum, comments="#", ndmin=2)
    nearest = np.abs(g[:, :1] - stamps[None, :]).argmin(0)
    if np.abs(g[nearest, 0] - stamps).max() > 0.02:
        sys.exit(f"{tum}: not every frame of times.txt has a pose within 0.02 s")
    return g[nearest, 1:4]


def run(images, K, gt, scale_mode, min_features):
    cv2.setNumThreads(1)
    fast = cv2.FastFeatureDetector_create(threshold=20, nonmaxSuppression=True)
    lk = dict(winSize=(21, 21), maxLevel=3,
              criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01))
    R_total, t_total = np.eye(3), np.zeros(3)
    rotations, positions = [R_total], [t_total]
    times, held = [], 0
    prev = cv2.imread(str(images[0]), cv2.IMREAD_GRAYSCALE)
    pts = np.empty((0, 1, 2), np.float32)
    for k in range(1, len(images)):
        cur = cv2.imread(str(images[k]), cv2.IMREAD_GRAYSCALE)
        t0 = time.perf_counter()
        if len(pts) < min_features:
            pts = cv2.KeyPoint_convert(fast.detect(prev)).reshape(-1, 1, 2)
        nxt, status, _ = cv2.calcOpticalFlowPyrLK(prev, cur, pts, None, **lk)
        good = status.reshape(-1) == 1
        p0, pts = pts[good], nxt[good]
        E = None
        if len(pts) >= 5:
            E, _ = cv2.findEssentialMat(p0, pts, K, method=cv2.RANSAC, prob=0.999, threshold=1.0)
        if E is not None and E.shape == (3, 3):
            _, R, t, _ = cv2.recoverPose(E, p0, pts, K)
            s = 1.0 if scale_mode == "unit" else float(np.linalg.norm(gt[k] - gt[k - 1]))
            t_total = t_total + s * R_total @ (-R.T @ t.reshape(3))
            R_total = R_total @ R.T
        else:
            held += 1
        times.append(time.perf_counter() - t0)
        rotations.append(R_total)
        positions.append(t_total)
        prev = cur
    return rotations, positions, np.array(times), held


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("seq", help="KITTI odometry sequence folder")
    ap.add_argument("out", help="trajectory to write (TUM format)")
    ap.add_argument("--scale", choices=("unit", "groundtruth"), default="unit",
                    help="step length: 1, or the ground truth's (an upper bound)")
    ap.add_argument("--min-features", type=int, default=2000,
                    help="re-detect FAST corners when fewer points are tracked")
    ap.add_argument("--frames", type=int, default=10 ** 9, help="use the first N frames only")
    ap.add_argument("--poses", help="KITTI poses file (default SEQ/poses.txt)")
    ap.add_argument("--slam", default=str(ROOT / "target" / "release" / "slam"),
                    help="the slam binary, for `slam eval --scale`")
    args = ap.parse_args()
    seq, out = pathlib.Path(args.seq), pathlib.Path(args.out)
    images, stamps, K = load_sequence(seq)
    images, stamps = images[:args.frames], stamps[:args.frames]
    poses = pathlib.Path(args.poses) if args.poses else seq / "poses.txt"
    gt = ground_truth_positions(seq, poses, stamps)
    if gt is None and args.scale == "groundtruth":
        sys.exit(f"{seq}: --scale groundtruth needs poses.txt or groundtruth.txt")

    rotations, positions, times, held = run(images, K, gt, args.scale, args.min_features)
    write_tum(out, stamps, rotations, positions)
    print(f"{seq}: {len(images)} frames, --scale {args.scale}, {held} pairs held")
    print(f"time per frame pair  median {np.median(times) * 1e3:.2f} ms  mean {times.mean() * 1e3:.2f} ms")

    gt_tum = seq / "groundtruth.txt"
    if not gt_tum.exists():
        if gt is None:
            return
        gt_tum = out.with_suffix(".gt.txt")
        m = load_kitti_poses(poses, len(stamps))
        write_tum(gt_tum, stamps, m[:, :, :3], m[:, :, 3])
        print(f"ground truth written to {gt_tum}")
    cmd = [args.slam, "eval", "--scale", "--json", str(gt_tum), str(out)]
    if not pathlib.Path(args.slam).exists():
        print("Sim(3) ATE: run " + " ".join(cmd[:3] + cmd[4:]))
        return
    ate = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True).stdout)["ate"]
    print(f"Sim(3) ATE rmse {ate['m']['rmse']:.4f} m  (scale {ate['scale']:.4f}, {ate['pairs']} pairs)")


if __name__ == "__main__":
    main()
