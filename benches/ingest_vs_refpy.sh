#!/usr/bin/env bash
# Ingest of the 31 shared pose meshes (heatseek-ingest, as `heatseek index --jobs 2 --views 0`
# runs it: one description per mesh, like refpy; the `ingest` example, so only
# mesh..ingest must build) against the Python
# reference's per-mesh time (load + Laplacian + eigensolve + HKS + SI-HKS, summed over the
# same meshes), in one run on the same machine; then peak memory (/usr/bin/time -v) of
# indexing the 31 meshes vs 310 (10 copies, each made distinct by a trailing comment line,
# so nothing is served from the cache and every shape is computed).
#
#   benches/ingest_vs_refpy.sh [--skip-310]
#
# refpy runs with backend igl-bary (barycentric mass, as heatseek), k = 100, one BLAS
# thread (OPENBLAS_NUM_THREADS=1, as its README asks for speed comparisons), and the same
# τ window heatseek chose for the library. heatseek runs with an empty cache (the cache
# writes are included in its time). Sets up .venv-refpy (git-ignored) on first use.
set -euo pipefail
# shellcheck source=benches/refpy_env.sh
source "$(dirname "$0")/refpy_env.sh"
OUT=$ROOT/benches/out/ingest
SKIP310=0
[ "${1:-}" = "--skip-310" ] && SKIP310=1
mkdir -p "$OUT"
cd "$ROOT"
cargo build -q --release -p heatseek-ingest --example ingest
HS=$ROOT/target/release/examples/ingest

run_hs() { # name dir jobs [views] -> $OUT/name.{json,time}
  rm -rf "$OUT/$1.hsx" "$OUT/$1.cache"
  /usr/bin/time -v -o "$OUT/$1.time" "$HS" "$2" "$OUT/$1.hsx" --jobs "$3" \
    --cache "$OUT/$1.cache" --views "${4:-0}" >"$OUT/$1.json"
}

echo "== heatseek index, 31 meshes, --jobs 2" >&2
run_hs lib31 "$SHARED/poses" 2
WIN=$(python3 -c "import json;w=json.load(open('$OUT/lib31.json'))['summary']['window'];print(w['min'],w['max'],w['step'])")
read -r TMIN TMAX TSTEP <<<"$WIN"
echo "   window $TMIN..$TMAX step $TSTEP" >&2

echo "== refpy, 31 meshes (one BLAS thread)" >&2
for f in "$SHARED"/poses/*/*.obj; do
  n=$(basename "$f" .obj)
  OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 \
    "$VENV/bin/python" "$REFPY/sihks_ref.py" "$f" --out "$OUT/$n.refpy.json" \
    --backends igl-bary --tau-min "$TMIN" --tau-max "$TMAX" --tau-step "$TSTEP" >/dev/null
done

echo "== heatseek index again after refpy (same load conditions on both sides)" >&2
run_hs lib31b "$SHARED/poses" 2
echo "== heatseek index with the default 4 partial views per shape (5 descriptions each)" >&2
run_hs lib31v "$SHARED/poses" 2 4

if [ $SKIP310 = 0 ]; then
  echo "== 310 distinct meshes (10 copies), --jobs 2" >&2
  rm -rf "$OUT/lib310"
  for c in $(seq 0 9); do
    for f in "$SHARED"/poses/*/*.obj; do
      cls=$(basename "$(dirname "$f")")
      mkdir -p "$OUT/lib310/copy$c/$cls"
      { cat "$f"; echo "# copy $c"; } >"$OUT/lib310/copy$c/$cls/$(basename "$f")"
    done
  done
  run_hs lib310 "$OUT/lib310" 2
fi

python3 - "$OUT" "$SKIP310" <<'PY'
import json, re, sys, glob, os
out, skip = sys.argv[1], sys.argv[2] == "1"
def tv(name):
    t = open(f"{out}/{name}.time").read()
    wall = re.search(r"Elapsed \(wall clock\) time.*: (.*)", t).group(1)
    parts = [float(x) for x in wall.split(":")]
    secs = sum(p * 60 ** i for i, p in enumerate(reversed(parts)))
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", t).group(1))
    return secs, rss / 1024
ref = 0.0
per = []
for f in sorted(glob.glob(f"{out}/*.refpy.json")):
    r = json.load(open(f))
    b = r["backends"]["igl-bary"]["timings_s"]
    s = r["timings_s"]["load"] + b["laplacian"] + b["eigensolve"] + b["hks"] + b["sihks"]
    per.append(s); ref += s
per.sort()
rows = []
for name in ["lib31", "lib31b", "lib31v"] + ([] if skip else ["lib310"]):
    j = json.load(open(f"{out}/{name}.json"))
    wall, rss = tv(name)
    rows.append((name, j["shapes"], j["summary"]["computed"], wall, rss,
                 j["summary"]["timings"]["spectrum_sum_s"], j["summary"]["timings"]["vocabulary_s"]))
print(f"refpy (igl-bary, 1 BLAS thread): {len(per)} meshes, sum {ref:.1f} s, median {per[len(per)//2]:.2f} s/mesh")
print()
print("| run | shapes | computed | wall s | peak RSS MiB | Σ spectrum s | vocab s | refpy Σ / wall |")
print("|---|---|---|---|---|---|---|---|")
for n, sh, c, w, r, sp, vo in rows:
    ratio = f"{ref / w:.2f}x" if sh == 31 else "-"
    print(f"| {n} | {sh} | {c} | {w:.1f} | {r:.0f} | {sp:.1f} | {vo:.2f} | {ratio} |")
if not skip:
    print()
    print(f"peak RSS 310 / 31: {rows[-1][4] / rows[0][4]:.2f}x (shapes 10x); wall 310 / 31: {rows[-1][3] / rows[0][3]:.1f}x")
PY
