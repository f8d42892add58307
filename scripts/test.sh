#!/usr/bin/env bash
# The test command: installs MuJoCo (verified, cached), builds every binary the process-level
# tests start, then runs the whole workspace's tests.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/fetch-mujoco.sh
cargo build --workspace --bins --locked
cargo test --workspace --locked -- "$@"
# The vendored clarabel's QDLDL tests, with the patch's own (third_party/clarabel/STAIRDOG_PATCH.md).
cargo test --manifest-path third_party/clarabel/Cargo.toml --target-dir target --locked --lib qdldl
