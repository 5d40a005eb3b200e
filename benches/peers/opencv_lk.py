#!/usr/bin/env python3
"""Our pyramidal Lucas-Kanade against cv2.calcOpticalFlowPyrLK on real KITTI 07 frames.

    cargo run --release --example lk_kitti
    python3 benches/peers/opencv_lk.py [--min-fraction 0.95]

For every pair written by the example (target/lk-kitti/pair_NNN.txt: x0 y0 x1 y1 status),
OpenCV tracks the same start points from the same frames (winSize 21x21, maxLevel 3,
criteria 30 iterations / 0.01 px, its default pyramid at scale 0.5). Where both succeed, the
script counts the points whose results lie within 0.5 px of each other, prints the fraction
and the time OpenCV took, and exits non-zero when the fraction is below --min-fraction.
"""
import argparse
import pathlib
import sys
import time

import cv2
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data" / "kitti07" / "image_0"))
    ap.add_argument("--min-fraction", type=float, default=0.95)
    ap.add_argument("--tolerance", type=float, default=0.5)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    pairs = sorted((ROOT / "target" / "lk-kitti").glob("pair_*.txt"))
    if not pairs:
        sys.exit("no target/lk-kitti/pair_*.txt: run `cargo run --release --example lk_kitti` first")
    frames = sorted(pathlib.Path(args.data).glob("*.png"))
    both = close = ours_only = theirs_only = total = 0
    seconds = 0.0
    dists = []
    for p in pairs:
        i = int(p.stem.split("_")[1])
        a = cv2.imread(str(frames[i]), cv2.IMREAD_GRAYSCALE)
        b = cv2.imread(str(frames[i + 1]), cv2.IMREAD_GRAYSCALE)
        rows = np.loadtxt(p, ndmin=2)
        p0 = rows[:, 0:2].astype(np.float32).reshape(-1, 1, 2)
        t0 = time.perf_counter()
        p1, st, _ = cv2.calcOpticalFlowPyrLK(
            a, b, p0, None, winSize=(21, 21), maxLevel=3,
            criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01),
        )
        seconds += time.perf_counter() - t0
        st = st.reshape(-1).astype(bool)
        ours_ok = rows[:, 4] > 0
        ok = st & ours_ok
        d = np.linalg.norm(rows[:, 2:4] - p1.reshape(-1, 2), axis=1)
        both += int(ok.sum())
        close += int((d[ok] <= args.tolerance).sum())
        dists.extend(d[ok].tolist())
        ours_only += int((ours_ok & ~st).sum())
        theirs_only += int((st & ~ours_ok).sum())
        total += len(rows)
    frac = close / max(both, 1)
    print(f"{len(pairs)} pairs, {total} start points; both tracked {both}, ours only {ours_only}, OpenCV only {theirs_only}")
    print(f"within {args.tolerance} px of OpenCV: {close}/{both} = {100 * frac:.2f}%  (median distance {np.median(dists):.4f} px)")
    print(f"OpenCV calcOpticalFlowPyrLK: {1e3 * seconds / len(pairs):.2f} ms per pair (no backward check)")
    if frac < args.min_fraction:
        sys.exit(f"fraction {frac:.4f} below {args.min_fraction}")


if __name__ == "__main__":
    main()
