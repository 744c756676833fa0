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
# Times are medians of --repeat runs (default 5), the three sides' runs interleaved.
set -euo pipefail
# shellcheck source=benches/refpy_env.sh
source "$(dirname "$0")/refpy_env.sh"
OUT=$ROOT/benches/out/vs_refpy
REPEAT=5
MESHES="cat-reference horse-reference horse-sub1 horse-sub2"
while [ $# -gt 0 ]; do
  case "$1" in
    --repeat) REPEAT=$2; shift 2 ;;
    --meshes) MESHES=$2; shift 2 ;;
    *) echo "unknown argument $1" >&2; exit 2 ;;
  esac
done
mkdir -p "$OUT/meshes"
cd "$ROOT"
# The root benchmark benches/spectral.rs, built once; its path is the one cargo reports.
# HEATSEEK_BENCH_BIN names an already built one instead (e.g. a copy built from another
# commit, for a before/after table on the same load).
BENCH_BIN=${HEATSEEK_BENCH_BIN:-$(cargo bench -q --bench spectral --no-run --message-format=json 2>/dev/null |
  sed -n 's/.*"executable":"\([^"]*\)".*/\1/p' | tail -n 1)}
[ -x "$BENCH_BIN" ] || { echo "could not build benches/spectral.rs" >&2; exit 1; }
bench() { "$BENCH_BIN" "$@"; }
# shellcheck disable=SC2086
bench --write-meshes "$OUT/meshes" $(for m in $MESHES; do printf -- '--only %s ' "$m"; done) >/dev/null
for m in $MESHES; do
  echo "== $m" >&2
  # Repeats interleaved (scipy, heatseek 1 thread, heatseek 2 threads, then again) so that
  # a burst of load on this shared machine hits both sides alike; medians are reported.
  for r in $(seq 1 "$REPEAT"); do
    OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 \
      "$VENV/bin/python" "$REFPY/sihks_ref.py" "$OUT/meshes/$m.obj" --out "$OUT/$m.refpy.$r.json" \
      --backends igl-bary --repeat 1 --tau-min -19 --tau-max 5 >&2
    RAYON_NUM_THREADS=1 bench --only "$m" --repeat 1 --json "$OUT/$m.hs1.$r.json" >&2
    RAYON_NUM_THREADS=2 bench --only "$m" --repeat 1 --json "$OUT/$m.hs2.$r.json" >&2
  done
done
python3 - "$OUT" "$REPEAT" $MESHES <<'EOF'
import json, statistics, sys
out, repeat, meshes = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
hdr = ("mesh", "vertices", "scipy s", "heatseek 1t s", "ratio 1t", "heatseek 2t s", "ratio 2t",
       "max rel dλ", "RSS MiB")
print("| " + " | ".join(hdr) + " |")
print("|" + "---|" * len(hdr))
for m in meshes:
    reps = range(1, repeat + 1)
    refs = [json.load(open(f"{out}/{m}.refpy.{r}.json"))["backends"]["igl-bary"] for r in reps]
    h1s = [json.load(open(f"{out}/{m}.hs1.{r}.json"))[0] for r in reps]
    h2s = [json.load(open(f"{out}/{m}.hs2.{r}.json"))[0] for r in reps]
    ref, ours = refs[0]["eigenvalues"], h1s[0]["eigenvalues"]
    floor = 1e-6 * max(ref)
    d = max(abs(a - b) / b for a, b in zip(ours, ref) if b >= floor)
    s = statistics.median(x["timings_s"]["eigensolve"] for x in refs)
    t1 = statistics.median(x["eigensolve_s"] for x in h1s)
    t2 = statistics.median(x["eigensolve_s"] for x in h2s)
    rss = max(x["peak_rss_mib"] for x in h1s)
    print(f"| {m} | {h1s[0]['vertices']} | {s:.3f} | {t1:.3f} | {s / t1:.1f}x "
          f"| {t2:.3f} | {s / t2:.1f}x | {d:.1e} | {rss:.0f} |")
EOF
