#!/usr/bin/env python3
"""Ours (back end off and full) beside the C++ OpenCV front end, on the same frames, one after
another in the same sitting: ATE rmse and the median / p99 time per frame.

usage: backend_vs_opencv.py [--slam BIN] [--peer SCRIPT] [--features N,N...] [--frame-path]
                            DATASET...

`--features N,N...` adds a column per N: ours, full, with `slam run --features N` (the keyframe
feature cap; the default is 500). `--frame-path` adds a column: ours, full, with the back end
on the frame path (`slam run --backend-thread off`; by default it runs on a thread of its own).

Each DATASET is a TUM folder written by `slam synth` (camera 525 525 319.5 239.5, depth factor
5000, groundtruth.txt) or a 7-Scenes folder (frame-XXXXXX.pose.txt; its ground truth is turned
into a TUM file in a temporary folder). Needs g++, pkg-config and libopencv-dev for the peer
(../shared/peers/opencv-frontend.sh). Standard library only.
"""
import argparse
import glob
import json
import math
import os
import re
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))


def quaternion(r):
    """(x, y, z, w) of a 3x3 rotation given as rows."""
    tr = r[0][0] + r[1][1] + r[2][2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        return ((r[2][1] - r[1][2]) / s, (r[0][2] - r[2][0]) / s, (r[1][0] - r[0][1]) / s, s / 4)
    if r[0][0] > r[1][1] and r[0][0] > r[2][2]:
        s = math.sqrt(1.0 + r[0][0] - r[1][1] - r[2][2]) * 2
        return (s / 4, (r[0][1] + r[1][0]) / s, (r[0][2] + r[2][0]) / s, (r[2][1] - r[1][2]) / s)
    if r[1][1] > r[2][2]:
        s = math.sqrt(1.0 + r[1][1] - r[0][0] - r[2][2]) * 2
        return ((r[0][1] + r[1][0]) / s, s / 4, (r[1][2] + r[2][1]) / s, (r[0][2] - r[2][0]) / s)
    s = math.sqrt(1.0 + r[2][2] - r[0][0] - r[1][1]) * 2
    return ((r[0][2] + r[2][0]) / s, (r[1][2] + r[2][1]) / s, s / 4, (r[1][0] - r[0][1]) / s)


def ground_truth(dataset, tmp):
    """The dataset's TUM ground truth, and the peer's extra arguments."""
    gt = os.path.join(dataset, "groundtruth.txt")
    if os.path.isfile(gt):
        return gt, ["525", "525", "319.5", "239.5", "5000"]
    poses = sorted(glob.glob(os.path.join(dataset, "frame-*.pose.txt")))
    if not poses:
        sys.exit(f"{dataset}: neither groundtruth.txt nor frame-*.pose.txt")
    out = os.path.join(tmp, os.path.basename(dataset.rstrip("/")) + "-gt.txt")
    with open(out, "w") as f:
        for p in poses:
            i = int(re.search(r"frame-(\d+)", p).group(1))
            m = [list(map(float, l.split())) for l in open(p) if l.strip()]
            q = quaternion([row[:3] for row in m[:3]])
            t = (m[0][3], m[1][3], m[2][3])
            f.write(f"{i / 30:.6f} {t[0]:.6f} {t[1]:.6f} {t[2]:.6f} {q[0]:.8f} {q[1]:.8f} {q[2]:.8f} {q[3]:.8f}\n")
    return out, []


def ate(slam, gt, est):
    o = subprocess.run([slam, "eval", gt, est, "--json"], capture_output=True, text=True, check=True)
    return json.loads(o.stdout)["ate"]["m"]["rmse"]


def ours(slam, dataset, backend, tmp, features=None, thread=True):
    out = os.path.join(tmp, f"ours-{backend}-{features}-{thread}")
    cap = ["--features", str(features)] if features else []
    cap += [] if thread else ["--backend-thread", "off"]
    o = subprocess.run(
        [slam, "run", dataset, "--backend", backend, "--out", out, "--json"] + cap,
        capture_output=True, text=True, check=True,
    )
    j = json.loads(o.stdout)
    return os.path.join(out, "trajectory.txt"), j["time_per_frame_ms"]["median"], j["time_per_frame_ms"]["p99"], j["lost"]


def peer(script, dataset, extra, tmp):
    est = os.path.join(tmp, "peer.txt")
    o = subprocess.run([script, dataset, est] + extra, capture_output=True, text=True, check=True)
    j = json.loads(o.stdout.strip().splitlines()[-1])
    return est, j["median_ms"], j["p99_ms"], j["lost"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--slam", default=os.path.join(ROOT, "target", "release", "slam"))
    ap.add_argument("--peer", default=os.path.join(ROOT, "..", "shared", "peers", "opencv-frontend.sh"))
    ap.add_argument("--features", type=lambda v: [int(x) for x in v.split(",")], default=[],
                    help="comma-separated feature caps, e.g. 200,150")
    ap.add_argument("--frame-path", action="store_true",
                    help="add ours, full, with the back end on the frame path")
    ap.add_argument("datasets", nargs="+")
    a = ap.parse_args()
    extra_cols = " ours, full, back end on the frame path |" if a.frame_path else ""
    extra_cols += "".join(f" ours, full, {n} features |" for n in a.features)
    ncols = len(a.features) + int(a.frame_path)
    print("| sequence | ours, back end off: ATE cm / median ms / p99 ms | ours, full |" + extra_cols + " C++ OpenCV peer |")
    print("|---|---|---|" + "---|" * ncols + "---|")
    for d in a.datasets:
        with tempfile.TemporaryDirectory() as tmp:
            gt, extra = ground_truth(d, tmp)
            cells = []
            runs = [("off", None, True), ("full", None, True)]
            runs += [("full", None, False)] if a.frame_path else []
            runs += [("full", n, True) for n in a.features] + [("peer", None, True)]
            for run, n, thread in runs:
                if run == "peer":
                    est, med, p99, lost = peer(a.peer, d, extra, tmp)
                else:
                    est, med, p99, lost = ours(a.slam, d, run, tmp, n, thread)
                cells.append(f"{100 * ate(a.slam, gt, est):.2f} / {med:.2f} / {p99:.2f}" + (f" ({lost} lost)" if lost else ""))
            print(f"| {os.path.basename(d.rstrip('/'))} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
