"""Type stubs of the extension module heatseek._heatseek (use the package `heatseek`)."""

from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

class HeatseekError(Exception): ...
class MeshError(HeatseekError): ...
class SpectralError(HeatseekError): ...
class LibraryError(HeatseekError): ...
class LockError(LibraryError): ...
class EvalError(HeatseekError): ...

_F64 = npt.NDArray[np.float64]
_I64 = npt.NDArray[np.int64]
_F32 = npt.NDArray[np.float32]
_Window = Tuple[float, float, float]
_Answer = Tuple[List[Tuple[int, str, str, float, int]], List[str], List[str], int]

def read_mesh(path: str) -> Tuple[_F64, _I64]: ...
def read_shape(path: str) -> Tuple[_F64, _I64]: ...
def write_mesh(
    path: str, v: _F64, f: _I64, colors: Optional[npt.NDArray[np.uint8]] = None, binary: bool = True
) -> None: ...
def laplacian(v: _F64, f: _I64, mass: str) -> Tuple[_I64, _I64, _F64, int, _F64]: ...
def eigs_whole(v: _F64, f: _I64, k: int, mass: str) -> Tuple[_F64, _F64]: ...

class Spectrum:
    @property
    def n_vertices(self) -> int: ...
    @property
    def vertex_area(self) -> _F64: ...
    @property
    def components(self) -> List[Dict[str, Any]]: ...
    def dense(self) -> Tuple[_F64, _F64, _I64]: ...

def spectrum(
    v: _F64, f: _I64, k: int, mass: str, per_component: bool, min_component_vertices: int
) -> Spectrum: ...
def hks(s: Spectrum, times: Sequence[float]) -> _F32: ...
def log_spaced_times(window: _Window, alpha: float, count: int) -> List[float]: ...
def sihks(
    s: Spectrum,
    window: _Window,
    alpha: float,
    first_bin: int,
    bins: int,
    area_normalised: bool,
    finite_difference: bool,
) -> Tuple[_F32, npt.NDArray[np.bool_]]: ...
def sihks_band(s: Spectrum, alpha: float, area_normalised: bool) -> Tuple[float, float]: ...
def weyl_band(area: float, k: int) -> Tuple[float, float]: ...
def choose_window(
    bands: Sequence[Tuple[float, float]], scale_range: Tuple[float, float], step: float
) -> _Window: ...
def window_fit(
    band: Tuple[float, float], window: _Window, scale_range: Tuple[float, float]
) -> Dict[str, Any]: ...
def placement(band: Tuple[float, float], window: _Window) -> Tuple[int, bool]: ...
def windows() -> Tuple[_Window, _Window, float]: ...

class Library:
    @staticmethod
    def open(path: str) -> Library: ...
    @staticmethod
    def build(
        out: str,
        folder: Optional[str] = None,
        files: Optional[List[str]] = None,
        root: Optional[str] = None,
        class_: Optional[str] = None,
        jobs: int = 0,
        progress: bool = True,
        labels: Optional[str] = None,
        cache: Optional[str] = None,
        no_cache: bool = False,
        tau: Optional[_Window] = None,
        absolute_time: bool = False,
        vocab: Optional[int] = None,
        k: Optional[int] = None,
        bins: Optional[int] = None,
        seed: Optional[int] = None,
        sample_cap: Optional[int] = None,
        distance: Optional[str] = None,
        wait: bool = True,
    ) -> Tuple[Library, Dict[str, Any]]: ...
    @property
    def path(self) -> str: ...
    def __len__(self) -> int: ...
    def query(self, v: _F64, f: _I64, k: int = 10) -> _Answer: ...
    def query_file(self, path: str, k: int = 10) -> _Answer: ...
    def add(
        self,
        files: List[str],
        root: Optional[str] = None,
        class_: Optional[str] = None,
        jobs: int = 0,
        progress: bool = True,
        cache: Optional[str] = None,
        wait: bool = True,
    ) -> Dict[str, Any]: ...
    def remove(self, paths: List[str], wait: bool = True) -> List[str]: ...
    def info(self, shapes: bool = False) -> Dict[str, Any]: ...

def evaluate(
    collection: str,
    out: str,
    kinds: Optional[List[str]] = None,
    strengths: Optional[List[int]] = None,
    leave_one_out: bool = True,
    variant_sources: Optional[int] = None,
    labels: Optional[str] = None,
    cache: Optional[str] = None,
    seed: int = 1,
    hks_times: int = 6,
    eigenpairs: Optional[int] = None,
    vocab_size: Optional[int] = None,
    jobs: int = 0,
    progress: bool = True,
) -> Dict[str, Any]: ...
