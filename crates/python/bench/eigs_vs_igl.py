"""heatseek.eigs against igl.cotmatrix + igl.massmatrix + scipy eigsh, in one process.

    python eigs_vs_igl.py MESH... [--k 100] [--repeat 5]

For each mesh (read once with heatseek.read_mesh), times per repeat, interleaved:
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
    load = os.getloadavg()
    rows = []
    for path in a.meshes:
        V, F = heatseek.read_mesh(path)
        V = np.ascontiguousarray(V)
        F32 = np.ascontiguousarray(F.astype(np.int64))
        ts, th = [], []
        ref = ours = None
        for r in range(a.repeat):
            t0 = time.perf_counter()
            ref = scipy_eigs(V, F32, a.k)
            ts.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            ours, _ = heatseek.eigs(V, F32, k=a.k)
            th.append(time.perf_counter() - t0)
            print(f"{Path(path).stem} repeat {r + 1}: scipy {ts[-1]:.3f} s, heatseek {th[-1]:.3f} s",
                  file=sys.stderr)
        big = ref >= 1e-6 * ref.max()
        d = float(np.max(np.abs(ours[big] - ref[big]) / ref[big]))
        s, h = statistics.median(ts), statistics.median(th)
        rows.append((Path(path).stem, len(V), s, h, s / h, d))
    load_after = os.getloadavg()
    print(f"| mesh | vertices | igl + eigsh s | heatseek.eigs s | ratio | max rel dλ |")
    print("|---|---:|---:|---:|---:|---:|")
    for m, n, s, h, r, d in rows:
        print(f"| {m} | {n} | {s:.3f} | {h:.3f} | {r:.1f}x | {d:.1e} |")
    print(f"\nk = {a.k}, medians of {a.repeat} interleaved repeats, one thread each side; "
          f"load average {load[0]:.1f} before, {load_after[0]:.1f} after (2-core machine).")


if __name__ == "__main__":
    main()
