#!/usr/bin/env python3
"""Save, then load: one run over the whole sequence against two runs that share a map.

usage: map_save_load.py [--slam BIN] [--split N | --rerun N] DATASET...

For each DATASET (a `slam synth` TUM folder or a 7-Scenes folder, as
benches/peers/backend_vs_opencv.py reads them), in a temporary folder:
  whole   slam run D
  first   slam run D --frames N --save-map first.map
  second  slam run D --first-frame N --load-map first.map
  alone   slam run D --first-frame N                      (the second half in a frame of its own)
then `slam eval` of the whole run, of first + second concatenated (one alignment), and of
first + alone concatenated. N defaults to half the frames. Prints a Markdown table: ATE rmse in
cm, the ratio joined / whole, where the second run relocalised and in how many attempts.

With --rerun N instead: `slam run D --save-map whole.map`, then `slam run D --frames N
--load-map whole.map` (frames the map has seen, from its start: the run must find its place in
the map, not at its newest keyframes), and prints the whole run's ATE, the rerun's own ATE, the
rms distance between the rerun's poses and the whole run's at the same stamps (both in the
map's frame), and the share of the rerun's keyframe points associated with landmarks.
Standard library only.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, ".."))
sys.path.insert(0, os.path.join(HERE, "peers"))
from backend_vs_opencv import ate, ground_truth  # noqa: E402


def run(slam, args):
    o = subprocess.run([slam, "run", *args, "--json"], capture_output=True, text=True)
    if o.returncode != 0:
        sys.exit(f"slam run {' '.join(args)} failed:\n{o.stderr}")
    return json.loads(o.stdout)


def poses(path):
    return [l for l in open(path) if l.strip() and not l.startswith("#")]


def concatenate(parts, out):
    with open(out, "w") as f:
        for p in parts:
            f.writelines(poses(p))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--slam", default=os.path.join(ROOT, "target", "release", "slam"))
    ap.add_argument("--split", type=int, help="frames of the first run (default: half)")
    ap.add_argument("--rerun", type=int, help="rerun this many frames from the whole run's map")
    ap.add_argument("datasets", nargs="+")
    a = ap.parse_args()
    if a.rerun:
        return rerun(a)
    print("| sequence | whole run | first + second (loaded map) | ratio | first + second alone | relocalised |")
    print("|---|---|---|---|---|---|")
    for d in a.datasets:
        with tempfile.TemporaryDirectory() as tmp:
            gt, _ = ground_truth(d, tmp)
            o = lambda name: os.path.join(tmp, name)  # noqa: E731
            whole = run(a.slam, [d, "--out", o("whole")])
            n = a.split or whole["frames"] // 2
            run(a.slam, [d, "--frames", str(n), "--save-map", o("first.map"), "--out", o("first")])
            second = run(a.slam, [d, "--first-frame", str(n), "--load-map", o("first.map"), "--out", o("second")])
            run(a.slam, [d, "--first-frame", str(n), "--out", o("alone")])
            t = lambda run_dir: os.path.join(o(run_dir), "trajectory.txt")  # noqa: E731
            e_whole = ate(a.slam, gt, t("whole"))
            e_joined = ate(a.slam, gt, concatenate([t("first"), t("second")], o("joined.txt")))
            e_alone = ate(a.slam, gt, concatenate([t("first"), t("alone")], o("unjoined.txt")))
            m = second["backend"]["map_relocalisation"]
            where = (
                f"t = {m['stamp']:.3f} s, {m['attempts']} attempt(s), {m['inliers']} inliers, {m['ms']:.1f} ms"
                if m["stamp"] is not None
                else f"never ({m['attempts']} attempts)"
            )
            name = os.path.basename(d.rstrip("/"))
            print(
                f"| {name} ({whole['frames']} frames, split at {n}) | {100 * e_whole:.2f} | "
                f"{100 * e_joined:.2f} | {e_joined / e_whole:.3f} | {100 * e_alone:.2f} | {where} |",
                flush=True,
            )


def positions(path):
    out = {}
    for l in poses(path):
        v = l.split()
        out[round(float(v[0]), 3)] = tuple(map(float, v[1:4]))
    return out


def rerun(a):
    print("| sequence | whole run | rerun, own alignment | rms gap rerun - whole | associated | relocalised |")
    print("|---|---|---|---|---|---|")
    for d in a.datasets:
        with tempfile.TemporaryDirectory() as tmp:
            gt, _ = ground_truth(d, tmp)
            o = lambda name: os.path.join(tmp, name)  # noqa: E731
            run(a.slam, [d, "--save-map", o("whole.map"), "--out", o("whole")])
            again = run(a.slam, [d, "--frames", str(a.rerun), "--load-map", o("whole.map"), "--out", o("again")])
            w = positions(os.path.join(o("whole"), "trajectory.txt"))
            r = positions(os.path.join(o("again"), "trajectory.txt"))
            common = [t for t in r if t in w]
            gap = (sum(sum((r[t][i] - w[t][i]) ** 2 for i in range(3)) for t in common) / max(len(common), 1)) ** 0.5
            e_whole = ate(a.slam, gt, os.path.join(o("whole"), "trajectory.txt"))
            e_again = ate(a.slam, gt, os.path.join(o("again"), "trajectory.txt"))
            b = again["backend"]
            m = b["map_relocalisation"]
            where = f"t = {m['stamp']:.3f} s, {m['attempts']} attempt(s)" if m["stamp"] is not None else "never"
            name = os.path.basename(d.rstrip("/"))
            print(
                f"| {name} (frames 0-{a.rerun - 1}) | {100 * e_whole:.2f} | {100 * e_again:.2f} | "
                f"{100 * gap:.2f} | {100 * b['association_rate']:.1f}% | {where} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
