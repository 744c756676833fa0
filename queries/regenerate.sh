#!/bin/sh
# Regenerates the bundled example queries from the bundled library (index/): scaled
# (x10, x0.1, x0.01, x100), re-posed (articulation, a new pose of the class) and split
# (cut in two closed halves, moved apart) variants, with manifest.csv / manifest.json
# (source, class, kind, strength, seed, path). Deterministic: same bytes every time.
set -e
cd "$(dirname "$0")/.."
for d in queries/*/; do [ -d "$d" ] && rm -rf "$d"; done
cargo run --release -q -p heatseek -- variants index --out queries --seed 1 --quiet --pick \
quadruped/quadruped-00.ply=scale:2,\
hand/hand-01.ply=scale:1,\
genus2/genus2-02.ply=scale-down:2,\
ball-on-stand/ball-on-stand-01.ply=scale:3,\
biped/biped-02.ply=articulation:5,\
spider/spider-00.ply=articulation:5,\
tree/tree-01.ply=articulation:5,\
snake/snake-01.ply=articulation:5,\
dumbbell/dumbbell-00.ply=split:3,\
bird/bird-02.ply=split:2
