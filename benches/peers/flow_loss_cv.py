#!/usr/bin/env python3
"""OpenCV's pyramidal LK on the points of `examples/flow_loss.rs` (issue 13): for each point
of the CSV that example writes, track frame k -> k+1 with cv2.calcOpticalFlowPyrLK from the
same start (the true position), the same window and number of levels, then back, and apply
the same 1 px forward-backward check. Prints how many OpenCV keeps and how many of those lie
within 1 px of the truth, beside ours from the same CSV.

    python3 benches/peers/flow_loss_cv.py DIR CSV [--window 7] [--levels 4]
"""
import argparse
import csv
import os
import sys

import cv2
import numpy as np


def frames(folder):
    names = []
    with open(os.path.join(folder, "rgb.txt")) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            names.append(os.path.join(folder, line.split()[1]))
    return names


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("csv")
    ap.add_argument("--window", type=int, default=7)
    ap.add_argument("--levels", type=int, default=4)
    ap.add_argument("--fb", type=float, default=1.0)
    a = ap.parse_args()
    names = frames(a.dir)
    rows = list(csv.DictReader(open(a.csv)))
    by_frame = {}
    for r in rows:
        by_frame.setdefault(int(r["frame"]), []).append(r)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01)
    lk = dict(winSize=(a.window, a.window), maxLevel=a.levels - 1, criteria=crit,
              minEigThreshold=1e-4)
    n = kept = kept1 = fb = fwd1_of_fb = 0
    ours_kept = ours_kept1 = 0
    both_fb = 0
    for k, rs in sorted(by_frame.items()):
        g0 = cv2.imread(names[k], cv2.IMREAD_GRAYSCALE)
        g1 = cv2.imread(names[k + 1], cv2.IMREAD_GRAYSCALE)
        if g0 is None or g1 is None:
            sys.exit(f"{a.dir}: cannot read frame {k} or {k + 1}")
        p = np.array([[float(r["x"]), float(r["y"])] for r in rs], np.float32).reshape(-1, 1, 2)
        t = np.array([[float(r["truth_u"]), float(r["truth_v"])] for r in rs], np.float32).reshape(-1, 1, 2)
        q, st, _ = cv2.calcOpticalFlowPyrLK(g0, g1, p, t.copy(), flags=cv2.OPTFLOW_USE_INITIAL_FLOW, **lk)
        b, st2, _ = cv2.calcOpticalFlowPyrLK(g1, g0, q, p.copy(), flags=cv2.OPTFLOW_USE_INITIAL_FLOW, **lk)
        for i, r in enumerate(rs):
            n += 1
            err = float(np.linalg.norm(q[i, 0] - t[i, 0]))
            back = float(np.linalg.norm(b[i, 0] - p[i, 0]))
            ok = st[i, 0] == 1 and st2[i, 0] == 1 and back <= a.fb
            ours_ok = r["status"] == "Tracked"
            ours_err = float(np.hypot(float(r["u"]) - t[i, 0, 0], float(r["v"]) - t[i, 0, 1]))
            if ours_ok:
                ours_kept += 1
                ours_kept1 += ours_err <= 1.0
            if ok:
                kept += 1
                kept1 += err <= 1.0
            elif st[i, 0] == 1:
                fb += 1
                fwd1_of_fb += err <= 1.0
                both_fb += r["status"] == "ForwardBackward"
    pct = lambda x, y: 100.0 * x / max(y, 1)
    print(f"{a.dir}: {n} points, window {a.window}, {a.levels} levels, forward-backward {a.fb} px")
    print(f"  ours:   kept {ours_kept} ({pct(ours_kept, n):.1f}%), within 1 px {ours_kept1} ({pct(ours_kept1, ours_kept):.1f}% of kept)")
    print(f"  OpenCV: kept {kept} ({pct(kept, n):.1f}%), within 1 px {kept1} ({pct(kept1, kept):.1f}% of kept); "
          f"forward-backward rejects {fb}, of which forward within 1 px {fwd1_of_fb}, also rejected by ours {both_fb}")


if __name__ == "__main__":
    main()
