#!/usr/bin/env python3
"""OpenCV on the same images as `cargo bench --bench features`, side by side.

Reads the PGM copies that the Rust benchmark wrote to target/bench-images/, times
single-threaded OpenCV doing the same work, checks that cv2.FAST finds exactly our corners
(same positions, same scores), and prints both times and their ratio. The Rust times are the
criterion medians from target/criterion/.

    cargo bench --bench features
    python3 benches/peers/opencv_features.py

Work compared:
  fast      cv2.FAST_FEATURE_DETECTOR_TYPE_9_16, threshold 20, nonmaxSuppression=True
            (border 3) against our FAST on level 0 with the same parameters.
  pyramid   4 levels at scale 0.6, each made from the previous by cv2.GaussianBlur (3x3,
            [1 2 1]/4, the kernel we use at 0.6) then cv2.resize INTER_LINEAR; and, as a
            cheaper reference, cv2.resize INTER_AREA; against our fixed-point pyramid.
"""
import json
import pathlib
import sys
import time

import cv2
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]
IMAGES = ROOT / "target" / "bench-images"
CRITERION = ROOT / "target" / "criterion"


def median_time(fn, repeat=200, min_seconds=1.0):
    fn()
    times = []
    start = time.perf_counter()
    while len(times) < repeat or time.perf_counter() - start < min_seconds:
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
        if len(times) > 20 * repeat:
            break
    return float(np.median(times))


def rust_median(group, bench):
    est = CRITERION / group.replace("/", "_") / bench / "new" / "estimates.json"
    if not est.exists():
        # criterion keeps the group name with '/' replaced by '_'
        cands = list(CRITERION.glob(f"*{group.split('/')[-1]}*/{bench}*/new/estimates.json"))
        if not cands:
            return None
        est = cands[0]
    with open(est) as f:
        return json.load(f)["median"]["point_estimate"] * 1e-9


def pyramid_blur_linear(img, levels=4, scale=0.6):
    out = [img]
    for _ in range(1, levels):
        prev = out[-1]
        w = max(1, int(round(prev.shape[1] * scale)))
        h = max(1, int(round(prev.shape[0] * scale)))
        blurred = cv2.GaussianBlur(prev, (3, 3), 0)
        out.append(cv2.resize(blurred, (w, h), interpolation=cv2.INTER_LINEAR))
    return out


def pyramid_area(img, levels=4, scale=0.6):
    out = [img]
    for _ in range(1, levels):
        prev = out[-1]
        w = max(1, int(round(prev.shape[1] * scale)))
        h = max(1, int(round(prev.shape[0] * scale)))
        out.append(cv2.resize(prev, (w, h), interpolation=cv2.INTER_AREA))
    return out


def main():
    import argparse

    ap = argparse.ArgumentParser()
    ap.add_argument("--check-only", action="store_true",
                    help="only compare the corners with cv2.FAST (no timing); for CI")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    if not IMAGES.exists():
        sys.exit(f"{IMAGES}: missing; run `cargo bench --bench features` first")
    avx2 = cv2.checkHardwareSupport(11)  # CV_CPU_AVX2
    print(f"OpenCV {cv2.__version__}, single thread, CPU has AVX2: {avx2}")
    print(f"{'image':<22} {'work':<22} {'ours':>10} {'OpenCV':>10} {'ours/OpenCV':>12}")
    mismatches = 0
    for pgm in sorted(IMAGES.glob("*.pgm")):
        name = pgm.stem
        img = cv2.imread(str(pgm), cv2.IMREAD_UNCHANGED)
        group = f"features/{name}"
        fast = cv2.FastFeatureDetector_create(
            threshold=20, nonmaxSuppression=True, type=cv2.FAST_FEATURE_DETECTOR_TYPE_9_16
        )
        kps = fast.detect(img)
        theirs = sorted((int(k.pt[0]), int(k.pt[1]), int(k.response)) for k in kps)
        ours_file = IMAGES / f"{name}.fast.txt"
        if ours_file.exists():
            ours = sorted(tuple(map(int, l.split())) for l in ours_file.read_text().split("\n") if l)
            same = ours == theirs
            mismatches += 0 if same else 1
            print(f"{name:<22} {'fast corners':<22} {len(ours):>10} {len(theirs):>10} {'identical' if same else 'DIFFERENT':>12}")
        else:
            mismatches += 1
            print(f"{name}: {ours_file} missing")
        if args.check_only:
            continue
        t_cv = median_time(lambda: fast.detect(img))
        t_us = rust_median(group, "fast")
        row(name, "fast (level 0)", t_us, t_cv)
        t_cv = median_time(lambda: pyramid_blur_linear(img))
        t_us = rust_median(group, "pyramid")
        row(name, "pyramid blur+linear", t_us, t_cv)
        t_cv = median_time(lambda: pyramid_area(img))
        row(name, "pyramid INTER_AREA", t_us, t_cv)
    if mismatches:
        sys.exit(f"{mismatches} image(s) where cv2.FAST and our FAST disagree")


def row(name, work, ours, theirs):
    o = f"{ours * 1e3:.3f} ms" if ours else "n/a"
    ratio = f"{ours / theirs:.2f}" if ours else "n/a"
    print(f"{name:<22} {work:<22} {o:>10} {theirs * 1e3:.3f} ms {ratio:>11}")


if __name__ == "__main__":
    main()
