#!/usr/bin/env bash
# heatseek.eigs vs igl.cotmatrix + scipy eigsh, one process, one thread each side, on the
# four meshes of benches/vs_refpy.sh (the cat and horse reference poses, the horse
# subdivided once and twice by heatseek's midpoint code).
#
#   crates/python/bench/run.sh [--repeat N] [--meshes "cat-reference horse-reference horse-sub1 horse-sub2"]
#
# Uses the Python reference's virtualenv (.venv-refpy, made by benches/refpy_env.sh from
# ../shared/tools/refpy/requirements.txt), installs the package into it from this checkout
# (pip install ./crates/python) and runs eigs_vs_igl.py under nice (which reads the shared
# OBJs and subdivides the horse itself).
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
# As benches/refpy_env.sh (which finds the root from its caller's folder, one level up).
ROOT=$(cd "$HERE/../../.." && pwd)
SHARED=${HEATSEEK_SHARED_DATA:-$ROOT/../shared/data}
REFPY=$(cd "$SHARED/../tools/refpy" && pwd)
VENV=$ROOT/.venv-refpy
if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c "import igl, scipy" 2>/dev/null; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q -r "$REFPY/requirements.txt"
fi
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
OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 RAYON_NUM_THREADS=1 \
  HEATSEEK_SHARED_DATA="$SHARED" nice -n 10 "$VENV/bin/python" "$HERE/eigs_vs_igl.py" \
  --repeat "$REPEAT" $MESHES
