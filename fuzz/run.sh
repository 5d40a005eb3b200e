#!/usr/bin/env bash
# Builds the fuzz targets and runs each for a fixed time on a copy of its corpus in
# fuzz/corpus/; fails on any crash, panic, timeout or out-of-memory. See fuzz/README.md.
#
#   fuzz/run.sh [SECONDS] [TARGET...]
#
# SECONDS: per target, default 20. TARGET: default all of them, one after the other.
# Environment: FUZZ_MAX_RUNS stops a target after that many executions as well (default: no
# limit); FUZZ_NICE is the niceness of the build and the runs (default 10); FUZZ_BUILD=0 runs
# the targets as last built.
# The corpus copies the runs grow are left in fuzz/corpus-work/ (not in the repository); a
# crashing input is kept in fuzz/artifacts/TARGET/.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$here"

seconds="${1:-20}"
shift || true
all_targets=(tracker octree tum kitti sevenscenes camera image bt ply)
if [ "$#" -gt 0 ]; then
    targets=("$@")
else
    targets=("${all_targets[@]}")
fi
niceness="${FUZZ_NICE:-10}"
max_runs="${FUZZ_MAX_RUNS:-0}"

if ! [[ "$seconds" =~ ^[0-9]+$ ]] || [ "$seconds" -lt 1 ]; then
    echo "fuzz/run.sh: SECONDS must be a whole number of at least 1, not '$seconds'" >&2
    exit 2
fi

# libFuzzer is C++, built by libfuzzer-sys with the system's compiler.
if ! command -v c++ >/dev/null 2>&1; then
    apt-get update -qq && apt-get install -y -qq g++
fi
if ! cargo fuzz --version >/dev/null 2>&1; then
    nice -n "$niceness" cargo install cargo-fuzz --locked
fi

# No sanitizer: they need a nightly compiler's runtime (docs/decisions.md). Debug
# assertions and overflow checks on, so that an overflow is a crash.
if [ "${FUZZ_BUILD:-1}" != 0 ]; then
    nice -n "$niceness" cargo fuzz build --sanitizer none --debug-assertions
fi
bin_dir="$here/target/x86_64-unknown-linux-gnu/release"

failed=()
printf '%-12s %12s %10s %8s %8s %s\n' target executions exec/s cov ft result
for t in "${targets[@]}"; do
    if [ ! -x "$bin_dir/$t" ] || [ ! -d "corpus/$t" ]; then
        echo "fuzz/run.sh: no target '$t' (targets: ${all_targets[*]})" >&2
        exit 2
    fi
    work="corpus-work/$t"
    mkdir -p "$work" "artifacts/$t"
    cp -n corpus/"$t"/* "$work"/
    log="corpus-work/$t.log"
    status=0
    nice -n "$niceness" "$bin_dir/$t" "$work" \
        -max_total_time="$seconds" -runs="$([ "$max_runs" -gt 0 ] && echo "$max_runs" || echo -1)" \
        -timeout=30 -rss_limit_mb=2048 -print_final_stats=1 \
        -artifact_prefix="artifacts/$t/" >"$log" 2>&1 || status=$?
    execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
    rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
    last=$(grep -E '^#[0-9]+' "$log" | tail -1 || true)
    cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")
    ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")
    if [ "$status" -eq 0 ]; then
        result=ok
    else
        result="FAILED (exit $status, log $here/$log)"
        failed+=("$t")
    fi
    printf '%-12s %12s %10s %8s %8s %s\n' "$t" "${execs:-?}" "${rate:-?}" "${cov:-?}" "${ft:-?}" "$result"
    if [ "$status" -ne 0 ]; then
        grep -E 'panicked|ERROR: libFuzzer|SUMMARY|Test unit written|^artifact_prefix' "$log" | head -8 >&2 || true
    fi
done

if [ "${#failed[@]}" -gt 0 ]; then
    echo "fuzz: ${#failed[@]} of ${#targets[@]} targets failed: ${failed[*]}" >&2
    exit 1
fi
echo "fuzz: ${#targets[@]} targets ran ${seconds} s each without a crash"
