#!/usr/bin/env bash
# The main job: build in release, then run the simulated robot (lying -> stand up -> trot) in
# lockstep and print a readable summary. Extra arguments go to `stairdog sim`, e.g.
#   scripts/demo.sh --duration 20 --vx 0.3        or        scripts/demo.sh --json
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/fetch-mujoco.sh
cargo build --release --workspace --bins --locked
exec target/release/stairdog sim --world flat --mode walk --vx 0.5 --duration 12 "$@"
