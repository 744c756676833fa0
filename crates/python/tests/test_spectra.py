"""Laplacian, eigenpairs, HKS and SI-HKS against scipy/ARPACK and against themselves."""

import json
import math

import numpy as np
import pytest
import scipy.sparse.linalg as sla

import heatseek
from conftest import FIXTURES, POSES


@pytest.fixture(scope="module")
def cat():
    return heatseek.read_mesh(POSES / "cat" / "cat-reference.ply")


def test_laplacian_is_the_cotangent_pencil(cat):
    V, F = cat
    W, A = heatseek.laplacian(V, F)
    n = len(V)
    assert W.shape == (n, n) and A.shape == (n, n)
    assert abs(W - W.T).max() < 1e-12
    assert np.abs(np.asarray(W.sum(axis=1))).max() < 1e-9
    # Barycentric mass: a third of every triangle's area per corner, so it sums to the area.
    e1, e2 = V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]
    area = 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1).sum()
    assert abs(A.diagonal().sum() - area) < 1e-12 * area
    _, Av = heatseek.laplacian(V, F, mass="voronoi")
    assert abs(Av.diagonal().sum() - area) < 1e-9 * area
    assert not np.allclose(Av.diagonal(), A.diagonal())


def test_eigenvalues_match_scipy_eigsh(cat):
    V, F = cat
    W, A = heatseek.laplacian(V, F)
    ref = np.sort(sla.eigsh(W.tocsc(), k=100, M=A.tocsc(), sigma=-1e-8, which="LM")[0])
    for per_component in (True, False):
        evals, evecs = heatseek.eigs(V, F, k=100, per_component=per_component)
        assert evals.shape == (100,) and evecs.shape == (len(V), 100)
        assert evals[0] == 0.0
        big = ref >= 1e-6 * ref.max()
        assert np.max(np.abs(evals[big] - ref[big]) / ref[big]) < 1e-9
        # A-orthonormal eigenvectors with small residuals.
        gram = evecs.T @ (A @ evecs)
        assert np.abs(gram - np.eye(100)).max() < 1e-9
        res = W @ evecs - (A @ evecs) * evals
        assert np.abs(res).max() < 1e-8 * np.abs(W).max() * np.abs(evecs).max()


def test_eigenvalues_match_the_python_reference(cat):
    """The bundled reference JSON: libigl + eigsh on the same mesh (backend igl-bary)."""
    V, F = cat
    ref = json.loads((FIXTURES / "reference" / "cat-reference.json").read_text())
    lam = np.array(ref["backends"]["igl-bary"]["eigenvalues"])
    evals, _ = heatseek.eigs(V, F, k=len(lam))
    big = lam >= 1e-6 * lam.max()
    assert np.max(np.abs(evals[big] - lam[big]) / lam[big]) < 1e-8


def two_parts(V, F, scale=1.0):
    V2 = V * scale + np.array([10.0, 0.0, 0.0])
    return np.vstack([V, V2]), np.vstack([F, F + len(V)])


def test_per_component_and_whole_mesh(cat):
    V, F = cat
    V2, F2 = two_parts(V, F, scale=2.0)
    evals, evecs, comp = heatseek.eigs(V2, F2, k=20, return_components=True)
    assert evals.shape == (40,) and evecs.shape == (2 * len(V), 40)
    assert list(comp) == [0] * 20 + [1] * 20
    one, _ = heatseek.eigs(V, F, k=20)
    # Each part has its own pairs: the second part is the first scaled by 2 (λ / 4).
    assert np.allclose(evals[:20], one, rtol=1e-9, atol=0)
    assert np.allclose(evals[20:], one / 4, rtol=1e-9, atol=0)
    assert np.all(evecs[len(V):, :20] == 0) and np.all(evecs[: len(V), 20:] == 0)
    # The plain whole-mesh problem: 20 pairs shared by both parts, two exact zeros.
    whole, wv = heatseek.eigs(V2, F2, k=20, per_component=False)
    assert whole.shape == (20,) and wv.shape == (2 * len(V), 20)
    assert list(whole[:2]) == [0.0, 0.0] and whole[2] > 0
    s = heatseek.spectrum(V2, F2, k=20)
    assert [c["evals"].shape for c in s.components] == [(20,), (20,)]
    assert s.components[1]["vertices"][0] == len(V)


def test_sihks_is_scale_invariant_and_hks_is_not(cat):
    V, F = cat
    s = heatseek.spectrum(V, F)
    D = heatseek.sihks(s)
    assert D.shape == (len(V), 6) and D.dtype == np.float32
    D10 = heatseek.sihks(V * 10.0, F)
    rel = np.linalg.norm(D10 - D, axis=1) / np.linalg.norm(D, axis=1)
    assert rel.mean() < 1e-4
    # Absolute time (the paper's) on its default window holds 10x too, less exactly.
    Da = heatseek.sihks(s, time="absolute")
    Da10 = heatseek.sihks(V * 10.0, F, time="absolute")
    assert (np.linalg.norm(Da10 - Da, axis=1) / np.linalg.norm(Da, axis=1)).mean() < 1e-2
    H = heatseek.hks(s, [0.01, 0.1])
    H10 = heatseek.hks(V * 10.0, F, [0.01, 0.1])
    assert H.shape == (len(V), 2) and not np.allclose(H, H10)
    assert heatseek.hks(s).shape == (len(V), 6)


def test_window_functions(cat):
    V, F = cat
    s = heatseek.spectrum(V, F)
    band = heatseek.informative_band(s, time="absolute")
    assert band[0] < band[1]
    w = heatseek.choose_window([band])
    assert heatseek.window_fit(band, w, (0.01, 100.0))["fits"]
    assert heatseek.placement(band, w) == (0, True)
    # The band of the cat scaled by 2^5 moves by 10 in τ; placement undoes it.
    far = (band[0] + 40, band[1] + 40)
    k, fits = heatseek.placement(far, w)
    assert fits and k == -20
    lo, hi = heatseek.weyl_band(1.0, 100)
    assert lo < hi
    # The area-normalised window is that band of a unit-area part, snapped to whole τ.
    w = heatseek.AREA_NORMALISED_WINDOW
    assert (w.min, w.max) == (math.floor(lo), math.ceil(hi)) == (-17.0, 2.0)
    assert w.samples == 153


def test_trimesh_style_inputs(cat):
    """Float32 vertices, int32 faces, lists: converted, not refused."""
    V, F = cat
    e1, _ = heatseek.eigs(V.astype(np.float32), F.astype(np.int32), k=8)
    e2, _ = heatseek.eigs(V.astype(np.float32).astype(np.float64), F, k=8)
    assert np.array_equal(e1, e2)
    tet_v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]
    tet_f = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
    ev, _ = heatseek.eigs(tet_v, tet_f, k=4, per_component=False)
    assert ev.shape == (4,) and ev[0] == 0.0
