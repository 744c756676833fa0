# Sourced by the benches that compare with the Python reference: where things are, and the
# reference's virtualenv (.venv-refpy, git-ignored), set up on first use.
ROOT=$(cd "$(dirname "${BASH_SOURCE[1]}")/.." && pwd)
SHARED=${HEATSEEK_SHARED_DATA:-$ROOT/../shared/data}
REFPY=$(cd "$SHARED/../tools/refpy" && pwd)
VENV=$ROOT/.venv-refpy
if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c "import igl, scipy" 2>/dev/null; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q -r "$REFPY/requirements.txt"
fi
