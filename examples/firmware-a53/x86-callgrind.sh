#!/usr/bin/env bash
# The x86-64 host's instructions per frame for the frames the Cortex-A53 firmware tracks: the
# host build of the same tracker (examples/firmware_reference.rs at the repository root: the
# host's tracker with TrackerConfig::new(640, 480)) under valgrind's callgrind, counting only
# inside the tracker's `process_with_prior` (`--toggle-collect`). Frame k's count is the total
# over the first k+1 frames minus that over the first k (one run per prefix of the
# recording, each rendered by examples/firmware_recording.rs). Prints `frame=K Ir=N` lines and
# `summary frames=N instructions_median=M instructions_max=X` (the firmware's summary's
# fields), comparable with run.sh's output.
#
# Usage: examples/firmware-a53/x86-callgrind.sh [FRAMES]   (default 10; needs valgrind)
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
frames="${1:-10}"
root="$here/../.."
command -v valgrind >/dev/null || {
    echo "x86-callgrind.sh: error: valgrind not found (Debian: apt-get install valgrind)" >&2
    exit 1
}
(cd "$root" && env -u CARGO_TARGET_DIR -u RUSTC cargo build --quiet --release \
    --example firmware_recording --example firmware_reference)
bin="$root/target/release/examples"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
prev=0
counts=()
for ((n = 1; n <= frames; n++)); do
    "$bin/firmware_recording" "$work/rec" "$n" 640x480 >/dev/null
    # The reference's exit status is not the point (with one frame it cannot compute an ATE).
    valgrind --tool=callgrind --callgrind-out-file="$work/cg.out" --collect-atstart=no \
        --toggle-collect='*Tracker*process_with_prior' \
        "$bin/firmware_reference" "$work/rec" >"$work/ref.txt" 2>"$work/vg.log" || true
    [[ "$(grep -c '^frame=' "$work/ref.txt")" == "$n" ]] || { cat "$work/vg.log" >&2; exit 1; }
    total="$(awk '/Collected :/ { print $4 }' "$work/vg.log")"
    [[ -n "$total" ]] || { cat "$work/vg.log" >&2; exit 1; }
    echo "frame=$((n - 1)) Ir=$((total - prev))"
    counts+=("$((total - prev))")
    prev="$total"
done
sorted=($(printf '%s\n' "${counts[@]}" | sort -n))
echo "summary frames=$frames instructions_median=${sorted[$((frames / 2))]} instructions_max=${sorted[$((frames - 1))]}"
