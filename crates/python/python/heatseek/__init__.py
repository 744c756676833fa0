"""heatseek: a search engine for 3D shapes, and fast Laplace–Beltrami spectra.

Meshes are numpy arrays: ``V`` float64 of shape (n, 3) and ``F`` integer of shape (m, 3)
(trimesh's ``mesh.vertices`` and ``mesh.faces`` as they are). Everything returned is a
numpy array (or a scipy.sparse matrix from :func:`laplacian`). Errors raise subclasses of
:class:`HeatseekError`, with the messages of the ``heatseek`` command line. The GIL is
released while heatseek computes, so threads run in parallel.

Mesh and spectra::

    V, F = heatseek.read_mesh("cat.obj")
    evals, evecs = heatseek.eigs(V, F, k=100)          # per connected component
    evals, evecs = heatseek.eigs(V, F, k=100, per_component=False)  # whole mesh
    W, A = heatseek.laplacian(V, F)                    # scipy.sparse
    D = heatseek.sihks(V, F)                           # (n, 6) scale-invariant HKS

Libraries (the ``heatseek index`` / ``query`` / ``add`` / ``remove`` / ``info`` commands)::

    lib = heatseek.Library.build("shapes/", "shapes.hsx")
    for hit in lib.query(V, F, k=5):
        print(hit.rank, hit.distance, hit.class_, hit.path)
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from typing import Any, Dict, List, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np

from . import _heatseek as _hs
from ._heatseek import (
    EvalError,
    HeatseekError,
    LibraryError,
    LockError,
    MeshError,
    Spectrum,
    SpectralError,
)

__all__ = [
    "HeatseekError",
    "MeshError",
    "SpectralError",
    "LibraryError",
    "LockError",
    "EvalError",
    "HeatseekWarning",
    "read_mesh",
    "read_shape",
    "write_mesh",
    "laplacian",
    "eigs",
    "spectrum",
    "Spectrum",
    "hks",
    "sihks",
    "TauWindow",
    "DEFAULT_WINDOW",
    "AREA_NORMALISED_WINDOW",
    "WINDOW_MARGIN",
    "informative_band",
    "weyl_band",
    "choose_window",
    "window_fit",
    "placement",
    "Library",
    "Hit",
    "evaluate",
]

PathLike = Union[str, "os.PathLike[str]"]


class HeatseekWarning(UserWarning):
    """A query whose ranking may be unreliable (its τ band is wider than the library's window)."""


class TauWindow(NamedTuple):
    """A uniform grid of τ = log₂ t samples: ``min, min + step, ..., max``."""

    min: float
    max: float
    step: float = 0.125

    @property
    def samples(self) -> int:
        """Number of τ samples."""
        return int(round((self.max - self.min) / self.step)) + 1


_default, _area, WINDOW_MARGIN = _hs.windows()
#: The absolute-time window (the paper's SI-HKS): about unit-size meshes, scaled 0.01×–100×.
DEFAULT_WINDOW = TauWindow(*_default)
#: The window of area-normalised time (what a library uses): every shape at every scale.
AREA_NORMALISED_WINDOW = TauWindow(*_area)
del _default, _area


def _mesh(V: Any, F: Any) -> Tuple[np.ndarray, np.ndarray]:
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.asarray(F)
    if F.dtype.kind not in "iu":
        if F.size and not np.all(np.mod(F, 1) == 0):
            raise MeshError("<arrays>: F must hold integer vertex indices")
    F = np.ascontiguousarray(F, dtype=np.int64)
    if V.ndim != 2 or F.ndim != 2:
        raise MeshError(
            f"<arrays>: V must have shape (n, 3) and F shape (m, 3), not {V.shape} and {F.shape}"
        )
    return V, F


def _check_mass(mass: str) -> str:
    if not isinstance(mass, str):
        raise TypeError(f"mass must be 'barycentric' or 'voronoi', not {mass!r}")
    return mass


def _check_k(k: int) -> int:
    k = int(k)
    if k < 1:
        raise ValueError(f"k must be at least 1, not {k}")
    return k


def read_mesh(path: PathLike) -> Tuple[np.ndarray, np.ndarray]:
    """Read an OBJ, OFF, PLY or STL file; return ``(V, F)``.

    ``V`` is float64 (n, 3), ``F`` int64 (m, 3). The mesh is validated and repaired as
    ``heatseek index`` does it: polygons fan-triangulated, degenerate and duplicate faces
    dropped, unreferenced vertices removed (the remaining vertices keep the file's order).

    Raises :class:`MeshError` naming the file and the line or element at fault.
    """
    return _hs.read_mesh(os.fspath(path))


def read_shape(path: PathLike) -> Tuple[np.ndarray, np.ndarray]:
    """Read a file as ``heatseek index`` does: a mesh, or a point cloud; return ``(V, F)``.

    A file that declares no faces (``.xyz``, a vertex-only PLY or OBJ, an OFF with 0 faces)
    is a point cloud: ``F`` is then empty, shape (0, 3), and ``V`` holds the points with
    non-finite and duplicate points refused or merged as the CLI does. Any other file is
    read exactly as :func:`read_mesh` reads it (which refuses a point cloud: "no faces").

    Raises :class:`MeshError` naming the file and the line or element at fault.
    """
    return _hs.read_shape(os.fspath(path))


def write_mesh(
    path: PathLike,
    V: Any,
    F: Any,
    colors: Optional[Any] = None,
    binary: bool = True,
) -> None:
    """Write a mesh; the format is the extension's (.obj, .off, .ply, .stl).

    ``colors`` (uint8, shape (n, 3)) are per-vertex RGB, written to PLY only (MeshLab shows
    them). PLY is binary little-endian unless ``binary=False``; positions are written as
    doubles in PLY, OBJ and OFF, so reading back gives the same numbers (STL stores float32).
    """
    V, F = _mesh(V, F)
    if colors is not None:
        c = np.asarray(colors)
        if c.dtype.kind == "f":
            c = np.clip(np.round(c * 255.0 if c.max(initial=0) <= 1.0 else c), 0, 255)
        colors = np.ascontiguousarray(c, dtype=np.uint8)
    _hs.write_mesh(os.fspath(path), V, F, colors, binary)


def laplacian(V: Any, F: Any, mass: str = "barycentric"):
    """Cotangent stiffness ``W`` and lumped mass ``A`` as scipy.sparse matrices.

    ``W`` (csc_matrix, n × n) is symmetric positive semi-definite with rows summing to zero
    (libigl's ``-cotmatrix``); ``A`` (dia_matrix) is the lumped mass: ``"barycentric"`` (a
    third of each incident triangle's area, libigl ``MASSMATRIX_TYPE_BARYCENTRIC``) or
    ``"voronoi"`` (Meyer's mixed Voronoi areas). The spectrum is ``W φ = λ A φ``, e.g.
    ``scipy.sparse.linalg.eigsh(W, k, M=A, sigma=-1e-8)``. Needs scipy (only this function
    does).
    """
    try:
        import scipy.sparse as sp
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "heatseek.laplacian returns scipy.sparse matrices: pip install scipy"
        ) from e
    V, F = _mesh(V, F)
    indptr, indices, data, n, a = _hs.laplacian(V, F, _check_mass(mass))
    W = sp.csc_matrix((data, indices, indptr), shape=(n, n))
    A = sp.diags(a, 0, shape=(n, n), format="dia")
    return W, A


def spectrum(
    V: Any,
    F: Any,
    k: int = 100,
    mass: str = "barycentric",
    per_component: bool = True,
    min_component_vertices: int = 50,
) -> Spectrum:
    """The eigenpairs of a mesh as heatseek's descriptors use them, kept for reuse.

    Each connected component is solved on its own (its own ``min(k, n_c)`` pairs and zero
    mode; ``k`` is trimmed so no degenerate eigenspace is cut), and components with fewer
    than ``min_component_vertices`` vertices get none. Pass the result to :func:`hks`,
    :func:`sihks` or :func:`informative_band` instead of ``V, F`` to skip the eigensolve.
    ``.components`` lists, per component, ``vertices``, ``evals``, ``evecs`` (n_c × k_c,
    A-orthonormal), ``area`` and ``too_small``; ``.dense()`` returns all of them side by
    side, as :func:`eigs` does.
    """
    V, F = _mesh(V, F)
    return _hs.spectrum(
        V, F, _check_k(k), _check_mass(mass), bool(per_component), int(min_component_vertices)
    )


def eigs(
    V: Any,
    F: Any,
    k: int = 100,
    mass: str = "barycentric",
    per_component: bool = True,
    min_component_vertices: int = 50,
    return_components: bool = False,
):
    """The smallest eigenpairs of the Laplace–Beltrami operator, ``W φ = λ A φ``.

    heatseek's shift-invert block Lanczos on a sparse Cholesky factor (several times
    faster than ``igl.cotmatrix`` + ``scipy.sparse.linalg.eigsh``). Returns
    ``(evals, evecs)``: ``evals`` float64 (K,), ``evecs`` float64 (n, K), A-orthonormal
    (``evecs.T @ A @ evecs = I`` with ``A`` from :func:`laplacian`). Zero modes are exactly
    0.0.

    ``per_component=True`` (the default, as heatseek's descriptors): every connected
    component is solved on its own, with its own ``min(k, n_c)`` pairs (trimmed so that no
    degenerate eigenspace is cut: a sphere may give 99 of 100) and its own zero mode;
    components under ``min_component_vertices`` vertices get none. The columns are grouped
    by component (components in order of their lowest vertex, each ascending), and each
    column is zero outside its component; ``return_components=True`` adds a third array,
    the component of every column. For a connected mesh this is the whole-mesh problem.

    ``per_component=False``: the plain whole-mesh problem, exactly what
    ``eigsh(W, k, M=A, sigma=...)`` solves: the ``k`` smallest pairs, ascending, one exact
    zero per connected component.

    With trimesh: ``heatseek.eigs(mesh.vertices, mesh.faces)``.
    """
    k = _check_k(k)
    mass = _check_mass(mass)
    V, F = _mesh(V, F)
    if not per_component:
        evals, evecs = _hs.eigs_whole(V, F, k, mass)
        if return_components:
            raise ValueError("return_components needs per_component=True")
        return evals, evecs
    s = _hs.spectrum(V, F, k, mass, True, int(min_component_vertices))
    evals, evecs, comp = s.dense()
    if return_components:
        return evals, evecs, comp
    return evals, evecs


def _as_spectrum(V: Any, F: Any, k: int, mass: str) -> Spectrum:
    if isinstance(V, Spectrum):
        if F is not None:
            raise TypeError("give either a Spectrum or V, F, not both")
        return V
    if F is None:
        raise TypeError("F (faces) is missing")
    return spectrum(V, F, k=k, mass=mass)


def hks(
    V: Any,
    F: Any = None,
    times: Optional[Sequence[float]] = None,
    *,
    k: int = 100,
    mass: str = "barycentric",
    count: int = 6,
    window: Optional[Tuple[float, float, float]] = None,
) -> np.ndarray:
    """Heat kernel signature ``h(x, t) = Σ exp(−λ_i t) φ_i(x)²``, float32 (n, len(times)).

    ``hks(V, F, times)`` or ``hks(spectrum, times)``. ``times`` are absolute diffusion
    times; without them, ``count`` times log-spaced over ``window`` (t = 2^τ, default
    :data:`DEFAULT_WINDOW`). Per connected component; vertices of too-small components get
    zero rows. Not scale-invariant: that is what :func:`sihks` is for.
    """
    if isinstance(V, Spectrum) and F is not None and times is None:
        F, times = None, F  # hks(spectrum, times)
    s = _as_spectrum(V, F, k, mass)
    if times is None:
        w = TauWindow(*(window or DEFAULT_WINDOW))
        times = _hs.log_spaced_times((float(w.min), float(w.max), float(w.step)), 2.0, int(count))
    times = [float(t) for t in times]
    if not all(t > 0 and np.isfinite(t) for t in times):
        raise ValueError("times must be finite and > 0")
    return _hs.hks(s, times)


def sihks(
    V: Any,
    F: Any = None,
    *,
    k: int = 100,
    mass: str = "barycentric",
    time: str = "area",
    window: Optional[Tuple[float, float, float]] = None,
    alpha: float = 2.0,
    first_bin: int = 1,
    bins: int = 6,
    finite_difference: bool = False,
    return_valid: bool = False,
):
    """Scale-invariant heat kernel signature (Bronstein & Kokkinos 2010), float32 (n, bins).

    ``V, F`` or a :class:`Spectrum` (then leave ``F`` out). Per connected component: the
    analytic log-derivative of the HKS along τ = log_α t over ``window``, then the modulus
    of its DFT at bins ``first_bin .. first_bin + bins − 1`` (DC skipped by default).

    ``time="area"`` (the default, what a library uses): time in units of each component's
    area, on :data:`AREA_NORMALISED_WINDOW` — invariant at every scale, no window to fall
    out of. ``time="absolute"``: the paper's SI-HKS on :data:`DEFAULT_WINDOW` (unit-size
    meshes scaled 0.01×–100×); see :func:`informative_band` and :func:`choose_window` for
    picking a window for your own data. ``finite_difference=True`` reproduces the Python
    reference's diff(log h) instead of the analytic derivative.

    Rows of components too small to describe are zero; ``return_valid=True`` also returns
    the boolean mask of described vertices.
    """
    if time not in ("area", "absolute"):
        raise ValueError(f"time must be 'area' or 'absolute', not {time!r}")
    area = time == "area"
    w = TauWindow(*(window or (AREA_NORMALISED_WINDOW if area else DEFAULT_WINDOW)))
    s = _as_spectrum(V, F, k, mass)
    D, valid = _hs.sihks(
        s,
        (float(w.min), float(w.max), float(w.step)),
        float(alpha),
        int(first_bin),
        int(bins),
        area,
        bool(finite_difference),
    )
    if return_valid:
        return D, valid
    return D


def informative_band(
    V: Any,
    F: Any = None,
    *,
    k: int = 100,
    mass: str = "barycentric",
    time: str = "area",
    alpha: float = 2.0,
) -> Tuple[float, float]:
    """The τ interval where a shape's SI-HKS signal lives, ``(lo, hi)``.

    From the eigenvalues: ``[log_α(0.01/λ_max), log_α(7/λ₁)]`` over the described
    components (in units of each component's area with ``time="area"``). A window must
    hold it with :data:`WINDOW_MARGIN` on both sides (:func:`window_fit`).
    """
    if time not in ("area", "absolute"):
        raise ValueError(f"time must be 'area' or 'absolute', not {time!r}")
    s = _as_spectrum(V, F, k, mass)
    return _hs.sihks_band(s, float(alpha), time == "area")


def weyl_band(area: float, k: int = 100) -> Tuple[float, float]:
    """The band estimated before any eigensolve, from the surface area (Weyl's law)."""
    return _hs.weyl_band(float(area), int(k))


def choose_window(
    bands: Sequence[Tuple[float, float]],
    scale_range: Tuple[float, float] = (0.01, 100.0),
    step: float = 0.125,
) -> TauWindow:
    """The window holding every band scaled by any factor in ``scale_range``, with margin.

    This is how ``heatseek index --absolute-time`` picks a library's window.
    """
    return TauWindow(*_hs.choose_window([tuple(map(float, b)) for b in bands],
                                        tuple(map(float, scale_range)), float(step)))


def window_fit(
    band: Tuple[float, float],
    window: Tuple[float, float, float],
    scale_range: Tuple[float, float] = (1.0, 1.0),
) -> Dict[str, Any]:
    """Does ``band``, scaled over ``scale_range``, fit ``window`` with margin?

    Returns ``{"fits", "suggested_scale", "room_below", "room_above"}`` (room in τ units,
    negative when the band sticks out).
    """
    return _hs.window_fit(tuple(map(float, band)), tuple(map(float, window)),
                          tuple(map(float, scale_range)))


def placement(band: Tuple[float, float], window: Tuple[float, float, float]) -> Tuple[int, bool]:
    """``(k, fits)``: describe the shape as if scaled by 2^k so its band fits the window.

    0 when it fits as given; this is what a library does with a query in other units.
    """
    return _hs.placement(tuple(map(float, band)), tuple(map(float, window)))


@dataclass(frozen=True)
class Hit:
    """One ranked library shape."""

    rank: int
    """1-based rank."""
    distance: float
    """Distance to the query (smaller is more similar)."""
    class_: str
    """The shape's class label."""
    path: str
    """Its path relative to the collection root, '/'-separated."""
    shape_id: int
    """Its id in the library."""


def _hits(answer) -> List[Hit]:
    hits, warns, _notes, _rescaled = answer
    for w in warns:
        warnings.warn(w, HeatseekWarning, stacklevel=3)
    return [Hit(rank=r, distance=float(d), class_=c, path=p, shape_id=i) for i, p, c, d, r in hits]


def _jobs(jobs: Optional[int]) -> int:
    if jobs is None:
        return 0
    jobs = int(jobs)
    if jobs < 1:
        raise ValueError(f"jobs must be at least 1 (or None: all cores), not {jobs}")
    return jobs


class Library:
    """A shape library (``.hsx`` index file): build it, open it, query it, change it.

    A ``Library`` is an immutable snapshot of the file, safe to query from several threads
    at once (the GIL is released during a query); :meth:`add` and :meth:`remove` write the
    file (one writer at a time, as the command line: a lock file ``LIB.hsx.lock``) and
    replace the snapshot.
    """

    __slots__ = ("_lib",)

    def __init__(self, _lib: "_hs.Library"):
        self._lib = _lib

    @classmethod
    def build(
        cls,
        folder_or_files: Union[PathLike, Sequence[PathLike]],
        out: PathLike,
        jobs: Optional[int] = None,
        progress: bool = True,
        *,
        root: Optional[PathLike] = None,
        class_: Optional[str] = None,
        labels: Optional[PathLike] = None,
        cache: Optional[PathLike] = None,
        no_cache: bool = False,
        tau: Optional[Tuple[float, float, float]] = None,
        absolute_time: bool = False,
        vocab: Optional[int] = None,
        k: Optional[int] = None,
        bins: Optional[int] = None,
        seed: Optional[int] = None,
        sample_cap: Optional[int] = None,
        distance: Optional[str] = None,
        wait: bool = True,
        return_summary: bool = False,
    ):
        """Build a library file, as ``heatseek index FOLDER -o OUT`` does.

        ``folder_or_files``: a folder (scanned recursively for .obj .off .ply .stl, sorted;
        class = parent folder, or ``labels``, a ``path,class`` CSV) or a list of mesh files
        (stored path relative to ``root``, class ``class_`` or the parent folder). The same
        files and parameters give a file byte-identical to the command line's, for any
        ``jobs`` (None: all cores). Descriptors are cached in ``cache`` (default
        ``OUT.cache`` beside the library, as the command line) unless ``no_cache``.

        Parameters as the command line's flags: ``tau`` (min, max[, step]) fixes the τ
        window, ``absolute_time`` the paper's SI-HKS, ``vocab`` words, ``k`` eigenpairs per
        component, ``bins``, ``seed``, ``sample_cap``, ``distance`` ("hellinger", the default, "l1", "l2", "tfidf").
        ``wait=False`` raises :class:`LockError` instead of waiting for another writer.
        Broken meshes are skipped and listed in the summary (``return_summary=True``
        returns ``(library, summary)``); Ctrl-C stops the build between shapes.
        """
        if isinstance(folder_or_files, (str, os.PathLike)):
            folder, files = os.fspath(folder_or_files), None
        else:
            folder, files = None, [os.fspath(f) for f in folder_or_files]
        if tau is not None:
            tau = tuple(float(x) for x in tau)
            if len(tau) == 2:
                tau = (tau[0], tau[1], DEFAULT_WINDOW.step)
            if len(tau) != 3:
                raise ValueError("tau is (min, max) or (min, max, step)")
        lib, summary = _hs.Library.build(
            os.fspath(out),
            folder=folder,
            files=files,
            root=None if root is None else os.fspath(root),
            class_=class_,
            jobs=_jobs(jobs),
            progress=bool(progress),
            labels=None if labels is None else os.fspath(labels),
            cache=None if cache is None else os.fspath(cache),
            no_cache=bool(no_cache),
            tau=tau,
            absolute_time=bool(absolute_time),
            vocab=vocab,
            k=k,
            bins=bins,
            seed=seed,
            sample_cap=sample_cap,
            distance=distance,
            wait=bool(wait),
        )
        if progress:
            _print_summary(summary)
        return (cls(lib), summary) if return_summary else cls(lib)

    @classmethod
    def open(cls, path: PathLike) -> "Library":
        """Open a library file (written by ``heatseek index`` or :meth:`build`)."""
        return cls(_hs.Library.open(os.fspath(path)))

    @property
    def path(self) -> str:
        """The library file."""
        return os.fspath(self._lib.path)

    def __len__(self) -> int:
        return len(self._lib)

    def __repr__(self) -> str:
        return repr(self._lib)

    def query(self, V: Any, F: Any, k: int = 10) -> List[Hit]:
        """Rank the library's shapes for a mesh given as arrays; the best ``k`` hits.

        The mesh is repaired as a file would be, described with the library's own
        parameters and ranked by its part-aware distance (exact search). A query in other
        units than the library is fine. A query whose band is too wide for the library's
        window warns with :class:`HeatseekWarning`.
        """
        V, F = _mesh(V, F)
        return _hits(self._lib.query(V, F, _check_k(k)))

    def query_file(self, path: PathLike, k: int = 10) -> List[Hit]:
        """:meth:`query` for a mesh file, as ``heatseek query LIB FILE -k K``."""
        return _hits(self._lib.query_file(os.fspath(path), _check_k(k)))

    def add(
        self,
        files: Union[PathLike, Sequence[PathLike]],
        root: Optional[PathLike] = None,
        class_: Optional[str] = None,
        jobs: Optional[int] = None,
        progress: bool = True,
        *,
        cache: Optional[PathLike] = None,
        wait: bool = True,
    ) -> Dict[str, Any]:
        """Add (or replace, by stored path) mesh files, as ``heatseek add`` does.

        The vocabulary and window stay; the stored path is relative to ``root`` (default:
        the path as given), the class ``class_`` or the parent folder. Returns the summary
        (``indexed``, ``skipped`` with reasons, ...). Ctrl-C stops it between shapes.
        """
        if isinstance(files, (str, os.PathLike)):
            files = [files]
        return self._lib.add(
            [os.fspath(f) for f in files],
            root=None if root is None else os.fspath(root),
            class_=class_,
            jobs=_jobs(jobs),
            progress=bool(progress),
            cache=None if cache is None else os.fspath(cache),
            wait=bool(wait),
        )

    def remove(self, paths: Union[str, Sequence[str]], *, wait: bool = True) -> List[str]:
        """Remove shapes by stored path (as :meth:`info` lists them); returns the paths that
        matched nothing (the others are removed)."""
        if isinstance(paths, str):
            paths = [paths]
        return self._lib.remove(list(paths), wait=bool(wait))

    def info(self, shapes: bool = False) -> Dict[str, Any]:
        """What ``heatseek info --json`` prints: parameters, vocabulary, classes, skipped
        files; ``shapes=True`` adds ``shape_list`` (id, path, class, vertices, band...)."""
        return self._lib.info(bool(shapes))


def _print_summary(s: Dict[str, Any]) -> None:
    import sys

    if not sys.stderr.isatty():
        return
    print(f"indexed {s['indexed']} shape(s); {len(s['skipped'])} skipped", file=sys.stderr)
    for k in s["skipped"]:
        print(f"  {k['path']}: {k['reason']}", file=sys.stderr)


def evaluate(
    collection: PathLike,
    out: PathLike,
    *,
    kinds: Optional[Sequence[str]] = None,
    strengths: Sequence[int] = (1, 2, 3, 4, 5),
    leave_one_out: bool = True,
    variant_sources: Optional[int] = None,
    labels: Optional[PathLike] = None,
    cache: Optional[PathLike] = None,
    seed: int = 1,
    hks_times: int = 6,
    eigenpairs: Optional[int] = None,
    vocab_size: Optional[int] = None,
    jobs: Optional[int] = None,
    progress: bool = True,
) -> Dict[str, Any]:
    """The retrieval benchmark, as ``heatseek eval COLLECTION --out OUT``.

    ``collection`` is a labelled folder (class = first sub-folder). Protocol 1:
    leave-one-out; protocol 2: every shape transformed by each variant kind (``kinds``,
    default all; ``[]`` for none) at each strength. Writes ``out/report.md``,
    ``out/report.json`` and SVG plots, and returns the report as a dict (``protocols`` →
    ``methods`` → ``overall`` with ``map``, ``nn``, ``ft``, ``st``...). ``cache`` keeps
    descriptors and every variant's eigenpairs for reruns. Long: progress lines go to
    stderr unless ``progress=False``.
    """
    return _hs.evaluate(
        os.fspath(collection),
        os.fspath(out),
        kinds=None if kinds is None else [str(k) for k in kinds],
        strengths=[int(s) for s in strengths],
        leave_one_out=bool(leave_one_out),
        variant_sources=variant_sources,
        labels=None if labels is None else os.fspath(labels),
        cache=None if cache is None else os.fspath(cache),
        seed=int(seed),
        hks_times=int(hks_times),
        eigenpairs=eigenpairs,
        vocab_size=vocab_size,
        jobs=_jobs(jobs),
        progress=bool(progress),
    )
