#!/usr/bin/env bash
# The main job: build in release, then run the simulated robot in lockstep — lying on the floor,
# standing up, trotting to a flight of five 0.08 m stairs it is told nothing about, up, across
# the landing and down (the blind stair gait, `--mode stairs`) — and print a readable summary.
# Extra arguments go to `stairdog sim`, e.g.
#   scripts/demo.sh --seed 7        scripts/demo.sh --rise 0.12 --run 0.26 --steps 6        scripts/demo.sh --json
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/fetch-mujoco.sh
cargo build --release --workspace --bins --locked
exec target/release/stairdog sim --world stairs --rise 0.08 --run 0.30 --steps 5 --down --duration 37 --record-estimates "$@"
