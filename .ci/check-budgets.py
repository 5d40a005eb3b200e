#!/usr/bin/env python3
"""Checks a Cortex-M7 firmware against budgets.toml.

Usage: .ci/check-budgets.py BUDGETS_TOML RUN_LOG FIRMWARE_OUT [TABLE]

RUN_LOG is what examples/firmware-m7/run.sh printed (its `sizes .text=.. ...` line);
FIRMWARE_OUT is what the firmware printed (its `summary ...` line). TABLE names the table of
BUDGETS_TOML that holds this firmware's figures: none (the default) for the top level, the
RGB-D tracker firmware `firmware-m7`; `object` for the object tracker firmware `object-m7`;
`backend` for the tracker with the back end, `backend-m7`, whose figures are per keyframe
too (`instructions_per_keyframe_*`, of the back end's work on a keyframe) and whose per-frame
median is of the tracker and the back end together; `a53` for the host's 640x480 tracker on the
Cortex-A53 (`examples/firmware-a53`).
Prints a table of measured against allowed and the goal, and exits 1 when any figure is above
its limit (or missing), or when the table has a figure this script does not measure.
"""
import re
import sys
import tomllib


def fields(path, prefix):
    """key=value pairs of the first line of `path` that starts with `prefix`."""
    with open(path, encoding="utf-8") as f:
        for n, line in enumerate(f, 1):
            if line.startswith(prefix):
                return dict(re.findall(r"([A-Za-z_.]+)=([0-9]+)", line)), n
    sys.exit(f"check-budgets: {path}: no line starting with '{prefix}'")


# Tables of budgets.toml that hold another firmware's figures (skipped at the top level).
FIRMWARE_TABLES = ("object", "backend", "a53")

# The figures each firmware's table holds (the top level's under None).
FIGURES = {
    None: (
        "static_ram_bytes",
        "data_bytes",
        "stack_peak_bytes",
        "flash_bytes",
        "instructions_per_frame_median",
        "instructions_per_frame_max",
    ),
    "backend": (
        "static_ram_bytes",
        "data_bytes",
        "stack_peak_bytes",
        "flash_bytes",
        "instructions_per_frame_median",
        "instructions_per_keyframe_median",
        "instructions_per_keyframe_max",
    ),
}
FIGURES["object"] = FIGURES[None]
# The Cortex-A53 firmware (examples/firmware-a53): no vector table of its own to count and no
# stack painting; its figures are RAM and instructions per 640x480 frame.
FIGURES["a53"] = (
    "static_ram_bytes",
    "instructions_per_frame_median",
    "instructions_per_frame_max",
)

# Where each figure comes from: the `sizes` line of the run log or the `summary` line.
SUMMARY_FIELDS = {
    "stack_peak_bytes": "stack_peak_bytes",
    "instructions_per_frame_median": "instructions_median",
    "instructions_per_frame_max": "instructions_max",
    "instructions_per_keyframe_median": "keyframe_instructions_median",
    "instructions_per_keyframe_max": "keyframe_instructions_max",
}


def main():
    if len(sys.argv) not in (4, 5):
        sys.exit(__doc__)
    budgets_path, log_path, out_path = sys.argv[1:4]
    table = sys.argv[4] if len(sys.argv) == 5 else None
    with open(budgets_path, "rb") as f:
        budgets = tomllib.load(f)
    if table is None:
        budgets = {k: v for k, v in budgets.items() if k not in FIRMWARE_TABLES}
    else:
        if table not in FIRMWARE_TABLES or not isinstance(budgets.get(table), dict):
            sys.exit(f"check-budgets: {budgets_path}: no firmware table [{table}]")
        budgets = budgets[table]
        budgets_path = f"{budgets_path} [{table}]"
    sizes, _ = fields(log_path, "sizes ")
    summary, _ = fields(out_path, "summary ")
    try:
        from_sizes = {
            "static_ram_bytes": int(sizes[".data"]) + int(sizes[".bss"]),
            # Initialised statics: each byte is also in flash and copied at start-up; a
            # `static` whose initial value is not all zero lands here whole.
            "data_bytes": int(sizes[".data"]),
            # .data's initial image is in flash too.
            "flash_bytes": int(sizes[".text"])
            + int(sizes[".rodata"])
            + int(sizes.get(".vector_table", 0))
            + int(sizes[".data"]),
        }
        measured = {}
        for name in FIGURES[table]:
            if name in from_sizes:
                measured[name] = from_sizes[name]
            else:
                measured[name] = int(summary[SUMMARY_FIELDS[name]])
    except KeyError as e:
        sys.exit(f"check-budgets: field {e} missing from {log_path} or {out_path}")
    failed = []
    print(f"{'budget':32} {'measured':>12} {'limit':>12} {'goal':>12}  status")
    for name, value in measured.items():
        b = budgets.get(name)
        if b is None or "limit" not in b:
            sys.exit(f"check-budgets: {budgets_path}: no [{name}] table with a `limit`")
        limit, goal = int(b["limit"]), int(b.get("goal", 0))
        ok = value <= limit
        goal_txt = f"{goal:,}" if goal else "-"
        goal_met = "" if not goal else (" (goal met)" if value <= goal else " (goal not met)")
        print(f"{name:32} {value:>12,} {limit:>12,} {goal_txt:>12}  {'ok' if ok else 'OVER BUDGET'}{goal_met}")
        if not ok:
            failed.append(name)
    for name in budgets:
        if name not in measured:
            sys.exit(f"check-budgets: {budgets_path}: [{name}] is not a figure this script measures")
    if failed:
        sys.exit(f"check-budgets: over budget: {', '.join(failed)} (see {budgets_path})")


if __name__ == "__main__":
    main()
