#!/bin/sh
# Regenerates the bundled default library: 12 synthetic classes x 3 poses, about 2500
# vertices each, binary PLY. Deterministic: the same command gives the same bytes.
# Run from anywhere; it rewrites index/<class>/ and index/synth.json only.
set -e
cd "$(dirname "$0")/.."
for d in index/*/; do [ -d "$d" ] && rm -rf "$d"; done
cargo run --release -q -p heatseek -- synth --out index --poses 3 --seed 1 --vertices 2500 --quiet
