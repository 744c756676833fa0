#!/usr/bin/env bash
# heatseek.eigs vs igl.cotmatrix + scipy eigsh, one process, one thread each side, on the
# four meshes of benches/vs_refpy.sh (the cat and horse reference poses, the horse
# subdivided once and twice by heatseek's midpoint code).
#
#   crates/python/bench/run.sh [--repeat N] [--meshes "cat-reference horse-reference horse-sub1 horse-sub2"]
#
# Uses the Python reference's virtualenv (.venv-refpy, made by benches/refpy_env.sh from
# ../shared/tools/refpy/requirements.txt), installs the package into it from this checkout
# (pip install ./crates/python), writes the meshes with the spectral benchmark
# (benches/out/vs_refpy/meshes, as vs_refpy.sh) and runs eigs_vs_igl.py under nice.
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
# shellcheck source=../../../benches/refpy_env.sh
source "$HERE/../../../benches/refpy_env.sh"
REPEAT=5
MESHES="cat-reference horse-reference horse-sub1 horse-sub2"
while [ $# -gt 0 ]; do
  case "$1" in
    --repeat) REPEAT=$2; shift 2 ;;
    --meshes) MESHES=$2; shift 2 ;;
    *) echo "unknown argument $1" >&2; exit 2 ;;
  esac
done
cd "$ROOT"
"$VENV/bin/pip" install -q ./crates/python
OUT=$ROOT/benches/out/vs_refpy/meshes
mkdir -p "$OUT"
missing=0
for m in $MESHES; do [ -f "$OUT/$m.obj" ] || missing=1; done
if [ "$missing" = 1 ]; then
  BENCH_BIN=$(cargo bench -q --bench spectral --no-run --message-format=json 2>/dev/null |
    sed -n 's/.*"executable":"\([^"]*\)".*/\1/p' | tail -n 1)
  # shellcheck disable=SC2046
  "$BENCH_BIN" --write-meshes "$OUT" $(for m in $MESHES; do printf -- '--only %s ' "$m"; done) >/dev/null
fi
OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 RAYON_NUM_THREADS=1 \
  nice -n 10 "$VENV/bin/python" "$HERE/eigs_vs_igl.py" --repeat "$REPEAT" \
  $(for m in $MESHES; do printf '%s ' "$OUT/$m.obj"; done)
