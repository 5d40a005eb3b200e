#!/usr/bin/env python3
"""The per-stage table of a tracker firmware's output (firmware-m7 or firmware-a53).

usage: stage-medians.py OUT

OUT is the firmware's output (run.sh's OUT file): one line per frame ending in
` instructions=total,pyramid,flow,cull,voting,ransac,pnp,keyframe`. Prints, per stage, the
median over the frames (the upper middle of an even count, as the firmware's summary line and
`budgets.toml` take it), the mean and the share of the summed instructions; `other` is the
tracker's work between the stages (prediction, bookkeeping). Standard library only.
"""
import statistics
import sys


def median(values):
    """The element at len / 2 of the sorted values (slam_core::conformance::median_max)."""
    return sorted(values)[len(values) // 2]

STAGES = ["pyramid", "flow", "cull", "voting", "ransac", "pnp", "keyframe"]


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__.strip().splitlines()[2])
    path = sys.argv[1]
    rows = []
    with open(path) as f:
        for n, line in enumerate(f, 1):
            field = next((w for w in line.split() if w.startswith("instructions=")), None)
            if field is None or not line.startswith("frame"):
                continue
            values = field.split("=", 1)[1].split(",")
            if len(values) != len(STAGES) + 1:
                sys.exit(f"{path}:{n}: expected instructions=total,{','.join(STAGES)} "
                         f"({len(STAGES) + 1} numbers), found {len(values)}")
            try:
                rows.append([int(v) for v in values])
            except ValueError:
                sys.exit(f"{path}:{n}: expected integers in {field}")
    if not rows:
        sys.exit(f"{path}: no frame line with instructions=")
    total = sum(r[0] for r in rows)
    print(f"{len(rows)} frames; instructions per frame: median, mean, share of the total")
    for i, name in enumerate(["total"] + STAGES):
        col = [r[i] for r in rows]
        print(f"{name:<10} {median(col):>14,} {statistics.mean(col):>14,.0f} "
              f"{100 * sum(col) / total:6.1f}%")
    rest = [r[0] - sum(r[1:]) for r in rows]
    print(f"{'other':<10} {median(rest):>14,} {statistics.mean(rest):>14,.0f} "
          f"{100 * sum(rest) / total:6.1f}%")


if __name__ == "__main__":
    main()
