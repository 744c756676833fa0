#!/usr/bin/env bash
# heatseek's eigensolve against the Python reference (libigl + scipy eigsh/ARPACK), same
# meshes, same machine, one run, interleaved per mesh so both see the same load.
#
#   benches/vs_refpy.sh [--repeat N] [--meshes "cat-reference horse-reference horse-sub1 horse-sub2"]
#
# Sets up ../shared/tools/refpy in .venv-refpy (git-ignored) on first use, writes the meshes
# (the horse subdivided by our own midpoint code) to benches/out/vs_refpy/meshes, then for
# each mesh runs refpy (backend igl-bary, OPENBLAS_NUM_THREADS=1) and the spectral benchmark
# with RAYON_NUM_THREADS=1 and =2 (barycentric mass, k = 100), and prints the table:
# mesh, vertices, scipy eigensolve s, heatseek eigensolve s (1 and 2 threads), ratios,
# max relative eigenvalue difference (over λ ≥ 1e-6·λ_max), heatseek peak RSS.
# "eigensolve" is factorization + Lanczos on both sides (Laplacian assembly excluded).
# Times are medians of --repeat runs.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
SHARED=${HEATSEEK_SHARED_DATA:-$ROOT/../shared/data}
REFPY=$(cd "$SHARED/../tools/refpy" && pwd)
VENV=$ROOT/.venv-refpy
OUT=$ROOT/benches/out/vs_refpy
REPEAT=3
MESHES="cat-reference horse-reference horse-sub1 horse-sub2"
while [ $# -gt 0 ]; do
  case "$1" in
    --repeat) REPEAT=$2; shift 2 ;;
    --meshes) MESHES=$2; shift 2 ;;
    *) echo "unknown argument $1" >&2; exit 2 ;;
  esac
done
mkdir -p "$OUT/meshes"
if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c "import igl, scipy" 2>/dev/null; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q -r "$REFPY/requirements.txt"
fi
cd "$ROOT"
# The root benchmark benches/spectral.rs, built once; its path is the one cargo reports.
BENCH_BIN=$(cargo bench -q --bench spectral --no-run --message-format=json 2>/dev/null |
  sed -n 's/.*"executable":"\([^"]*\)".*/\1/p' | tail -n 1)
[ -x "$BENCH_BIN" ] || { echo "could not build benches/spectral.rs" >&2; exit 1; }
bench() { "$BENCH_BIN" "$@"; }
# shellcheck disable=SC2086
bench --write-meshes "$OUT/meshes" $(for m in $MESHES; do printf -- '--only %s ' "$m"; done) >/dev/null
for m in $MESHES; do
  echo "== $m" >&2
  OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 \
    "$VENV/bin/python" "$REFPY/sihks_ref.py" "$OUT/meshes/$m.obj" --out "$OUT/$m.refpy.json" \
    --backends igl-bary --repeat "$REPEAT" --tau-min -19 --tau-max 5 >&2
  RAYON_NUM_THREADS=1 bench --only "$m" --repeat "$REPEAT" --json "$OUT/$m.hs1.json" >&2
  RAYON_NUM_THREADS=2 bench --only "$m" --repeat "$REPEAT" --json "$OUT/$m.hs2.json" >&2
done
python3 - "$OUT" $MESHES <<'EOF'
import json, sys
out, meshes = sys.argv[1], sys.argv[2:]
hdr = ("mesh", "vertices", "scipy s", "heatseek 1t s", "ratio 1t", "heatseek 2t s", "ratio 2t",
       "max rel dλ", "RSS MiB")
print("| " + " | ".join(hdr) + " |")
print("|" + "---|" * len(hdr))
for m in meshes:
    r = json.load(open(f"{out}/{m}.refpy.json"))["backends"]["igl-bary"]
    h1 = json.load(open(f"{out}/{m}.hs1.json"))[0]
    h2 = json.load(open(f"{out}/{m}.hs2.json"))[0]
    ref, ours = r["eigenvalues"], h1["eigenvalues"]
    floor = 1e-6 * max(ref)
    d = max(abs(a - b) / b for a, b in zip(ours, ref) if b >= floor)
    s = r["timings_s"]["eigensolve"]
    print(f"| {m} | {h1['vertices']} | {s:.3f} | {h1['eigensolve_s']:.3f} | {s / h1['eigensolve_s']:.1f}x "
          f"| {h2['eigensolve_s']:.3f} | {s / h2['eigensolve_s']:.1f}x | {d:.1e} | {h1['peak_rss_mib']:.0f} |")
EOF
