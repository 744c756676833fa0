"""heatseek.eigs against igl.cotmatrix + igl.massmatrix + scipy eigsh, in one process.

    python eigs_vs_igl.py MESH... [--k 100] [--repeat 5]

MESH is a mesh file, or a name of benches/vs_refpy.sh: cat-reference, horse-reference
(the shared data's OBJ, HEATSEEK_SHARED_DATA or ../shared/data) and horse-sub1,
horse-sub2 (the horse reference subdivided once and twice, midpoint 1→4: the same meshes
as heatseek's subdivide, up to vertex order). For each mesh (read once with
heatseek.read_mesh), times per repeat, interleaved:
  * scipy: L = -igl.cotmatrix(V, F); M = igl.massmatrix(V, F, BARYCENTRIC);
           eigsh(L, k, M=M, sigma=-1e-8, which="LM")   (the Python reference's pipeline)
  * heatseek: heatseek.eigs(V, F, k)                    (Laplacian assembly included)
and prints a Markdown table of medians, their ratio and the largest relative eigenvalue
difference (over λ ≥ 1e-6·λ_max). Set OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
RAYON_NUM_THREADS=1 before starting Python for one thread on both sides (run.sh does);
the threads actually used are checked and printed.
"""

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import igl
import numpy as np
import scipy.sparse.linalg as sla

import heatseek


def midpoint(V, F):
    """Midpoint 1→4 subdivision: one new vertex per edge."""
    e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    edges, inv = np.unique(e, axis=0, return_inverse=True)
    inv = inv.reshape(3, -1) + len(V)
    a, b, c = F.T
    ab, bc, ca = inv
    V2 = np.vstack([V, (V[edges[:, 0]] + V[edges[:, 1]]) / 2])
    F2 = np.concatenate([np.stack(t, axis=1) for t in
                         ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
    return V2, F2


def load(name):
    if os.path.exists(name):
        return Path(name).stem, heatseek.read_mesh(name)
    shared = Path(os.environ.get("HEATSEEK_SHARED_DATA",
                                 Path(__file__).resolve().parents[3] / ".." / "shared" / "data"))
    cls, _, kind = name.partition("-")
    V, F = heatseek.read_mesh(shared / "poses" / cls / f"{cls}-reference.obj")
    for _ in range(int(kind[3:]) if kind.startswith("sub") else 0):
        V, F = midpoint(V, F)
    return name, (np.ascontiguousarray(V), np.ascontiguousarray(F))


def scipy_eigs(V, F, k):
    L = -igl.cotmatrix(V, F)
    M = igl.massmatrix(V, F, igl.MASSMATRIX_TYPE_BARYCENTRIC)
    w, _ = sla.eigsh(L, k=k, M=M, sigma=-1e-8, which="LM")
    return np.sort(w)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("meshes", nargs="+")
    ap.add_argument("--k", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    try:
        from threadpoolctl import threadpool_info

        blas = sorted({(d.get("internal_api"), d.get("num_threads")) for d in threadpool_info()})
    except ImportError:
        blas = "threadpoolctl not installed"
    print(f"BLAS/OpenMP thread pools: {blas}; RAYON_NUM_THREADS={os.environ.get('RAYON_NUM_THREADS')}",
          file=sys.stderr)
    load_before = os.getloadavg()
    rows = []
    for path in a.meshes:
        name, (V, F32) = load(path)
        ts, th = [], []
        ref = ours = None
        for r in range(a.repeat):
            t0 = time.perf_counter()
            ref = scipy_eigs(V, F32, a.k)
            ts.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            ours, _ = heatseek.eigs(V, F32, k=a.k)
            th.append(time.perf_counter() - t0)
            print(f"{name} repeat {r + 1}: scipy {ts[-1]:.3f} s, heatseek {th[-1]:.3f} s",
                  file=sys.stderr)
        big = ref >= 1e-6 * ref.max()
        d = float(np.max(np.abs(ours[big] - ref[big]) / ref[big]))
        s, h = statistics.median(ts), statistics.median(th)
        rows.append((name, len(V), s, h, s / h, d))
    load_after = os.getloadavg()
    print(f"| mesh | vertices | igl + eigsh s | heatseek.eigs s | ratio | max rel dλ |")
    print("|---|---:|---:|---:|---:|---:|")
    for m, n, s, h, r, d in rows:
        print(f"| {m} | {n} | {s:.3f} | {h:.3f} | {r:.1f}x | {d:.1e} |")
    print(f"\nk = {a.k}, medians of {a.repeat} interleaved repeats, one thread each side; "
          f"load average {load_before[0]:.1f} before, {load_after[0]:.1f} after (2-core machine).")


if __name__ == "__main__":
    main()
