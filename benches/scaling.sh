#!/usr/bin/env bash
# How the eigensolve (k = 100, one thread) grows with the mesh: time, peak memory and the
# fitted exponent (least squares of ln t against ln n) from about 5k to 500k vertices.
#
#   HEATSEEK_SHARED_DATA=../shared/data benches/scaling.sh [--repeat N] [--families "horse synth-quadruped"] [--levels "0 1 2 3"]
#
# Meshes: our own midpoint subdivisions (1 → 4 triangles, `heatseek_mesh::subdivide`) of
# the shared horse's reference pose (8.4k → 34k → 135k → 539k vertices) and of pose 0 of
# the synthetic quadruped made near 5k vertices (5.1k → 20k → 81k → 325k). Each mesh runs in
# its own process of benches/spectral.rs (`--only FAMILY-subL`), so the peak RSS column is
# that mesh's alone (mesh, Laplacian, factor and Lanczos basis). Times are medians of
# --repeat runs (default 3; the largest level runs once).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
OUT=$ROOT/benches/out/scaling
REPEAT=3
FAMILIES="horse synth-quadruped"
LEVELS="0 1 2 3"
while [ $# -gt 0 ]; do
  case "$1" in
    --repeat) REPEAT=$2; shift 2 ;;
    --families) FAMILIES=$2; shift 2 ;;
    --levels) LEVELS=$2; shift 2 ;;
    *) echo "unknown argument $1" >&2; exit 2 ;;
  esac
done
mkdir -p "$OUT"
cd "$ROOT"
BENCH_BIN=${HEATSEEK_BENCH_BIN:-$(cargo bench -q --bench spectral --no-run --message-format=json 2>/dev/null |
  sed -n 's/.*"executable":"\([^"]*\)".*/\1/p' | tail -n 1)}
[ -x "$BENCH_BIN" ] || { echo "could not build benches/spectral.rs" >&2; exit 1; }
TOP=$(for l in $LEVELS; do echo "$l"; done | sort -n | tail -n 1)
RUNS=()
for f in $FAMILIES; do
  for l in $LEVELS; do
    m="$f-sub$l"
    r=$REPEAT
    [ "$l" = "$TOP" ] && r=1
    echo "== $m (repeat $r)" >&2
    RAYON_NUM_THREADS=1 "$BENCH_BIN" --only "$m" --repeat "$r" --json "$OUT/$m.json" >&2
    RUNS+=("$f:$OUT/$m.json")
  done
done
python3 - "${RUNS[@]}" <<'EOF'
import json, math, sys
rows = {}
for arg in sys.argv[1:]:
    fam, path = arg.split(":", 1)
    rows.setdefault(fam, []).append(json.load(open(path))[0])
print("| mesh | vertices | eigensolve s | factor s | Lanczos s | peak RSS MiB | residual |")
print("|---|---:|---:|---:|---:|---:|---:|")
fits = []
for fam, rs in rows.items():
    for r in rs:
        print(f"| {r['mesh']} | {r['vertices']} | {r['eigensolve_s']:.2f} | {r['factorization_s']:.2f} "
              f"| {r['lanczos_s']:.2f} | {r['peak_rss_mib']:.0f} | {r['quality']['residual']:.1e} |")
    x = [math.log(r["vertices"]) for r in rs]
    y = [math.log(r["eigensolve_s"]) for r in rs]
    if len(x) > 1:
        mx, my = sum(x) / len(x), sum(y) / len(y)
        b = sum((a - mx) * (c - my) for a, c in zip(x, y)) / sum((a - mx) ** 2 for a in x)
        fits.append(f"{fam}: t ∝ n^{b:.2f} ({rs[0]['vertices']}..{rs[-1]['vertices']} vertices)")
print()
for f in fits:
    print(f)
EOF
