#!/usr/bin/env bash
# Rebuilds tests/data/ from the shared data (see tests/data/README.md):
#   HEATSEEK_SHARED_DATA=../shared/data tests/data/make_fixtures.sh
# Needs cargo and python3 (standard library only). Every step checks its own output.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
shared="${HEATSEEK_SHARED_DATA:?set HEATSEEK_SHARED_DATA to the shared data folder}"
shared="$(cd "$shared" && pwd)"

# Meshes: OBJ -> binary little-endian PLY (double positions), checked bit-exact.
(cd "$root" && cargo run --release --example make_fixtures -- "$shared" "$here")

# Reference JSON: keep only what the tests read, with every number's text unchanged.
mkdir -p "$here/reference"
for class in cat horse lion; do
  python3 - "$shared/reference/$class-reference.json" "$here/reference/$class-reference.json" <<'EOF'
import json, re, sys

src, dst = sys.argv[1], sys.argv[2]
text = open(src).read()
# The reference was written by Python's json, so every float's text is repr(float(text)):
# checked here, which makes dumping the parsed values below reproduce the original text.
for tok in re.findall(r'(?<![\w"])-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?(?![\w"])', text):
    if any(c in tok for c in ".eE") and repr(float(tok)) != tok:
        sys.exit(f"{src}: number {tok} would not keep its text")
full = json.loads(text)
bary = full["backends"]["igl-bary"]
kept = {
    "source": "trimmed copy of " + src.split("/data/")[-1] + " (tests/data/make_fixtures.sh)",
    "mesh": full["mesh"],
    "params": full["params"],
    "checks": full["checks"],
    "backends": {
        "igl": {"eigenvalues": full["backends"]["igl"]["eigenvalues"]},
        "robust": {"eigenvalues": full["backends"]["robust"]["eigenvalues"]},
        "igl-bary": {
            "eigenvalues": bary["eigenvalues"],
            "vertices": {
                v: {"sihks6": d["sihks6"], "log_hks": d["log_hks"]}
                for v, d in bary["vertices"].items()
            },
        },
    },
}
out = json.dumps(kept, indent=1) + "\n"
# Every kept value equals the original's (floats compared exactly).
def same(a, b):
    if isinstance(a, dict):
        return all(same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a == b and type(a) is type(b)
back = json.loads(out)
del back["source"]
assert same(back, full), dst
open(dst, "w").write(out)
print(f"{dst}: {len(out)} bytes (of {len(text)})")
EOF
done
