#!/usr/bin/env bash
# Runs every cargo-fuzz target for a bounded time: `scripts/fuzz.sh SECONDS [TARGET...]`
# (default: all targets, 60 s each). Not part of CI. Needs nightly and cargo-fuzz
# (`cargo install cargo-fuzz`). Each target starts from its committed corpus (fuzz/corpus/T)
# and adds what it finds there; a crash leaves fuzz/artifacts/T/crash-* and stops the script
# with a non-zero exit: turn it into a regression test (docs/FUZZING.md).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
seconds="${1:-60}"
shift || true
targets=("$@")
if [[ ${#targets[@]} -eq 0 ]]; then
    targets=(can_frames messages configs)
fi
bash scripts/fetch-mujoco.sh >/dev/null
# The sim crate links MuJoCo dynamically (the config parsers target loads it).
export LD_LIBRARY_PATH="$PWD/third_party/mujoco/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
cd fuzz
for t in "${targets[@]}"; do
    mkdir -p "corpus/$t"
    echo "== fuzz $t for ${seconds} s"
    log="/tmp/stairdog-fuzz-$t.log"
    rc=0
    cargo +nightly fuzz run "$t" "corpus/$t" -- -max_total_time="$seconds" -print_final_stats=1 \
        >"$log" 2>&1 || rc=$?
    grep -E '^(#[0-9]+ *DONE|stat::number_of_executed_units|stat::new_units_added|SUMMARY)' "$log" || true
    if [[ $rc -ne 0 ]]; then
        tail -40 "$log"
        echo "== $t FAILED (exit $rc): see $log and fuzz/artifacts/$t/"
        exit 1
    fi
done
echo "== all targets ran ${seconds} s without a crash"
