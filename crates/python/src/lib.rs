//! heatseek for Python: the extension module `heatseek._heatseek`.
//!
//! A thin layer over the library crates, in the style of potpourri3d and robust_laplacian:
//! numpy arrays in, numpy arrays out, the crates' error messages as Python exceptions, the
//! GIL released while Rust computes. Nothing here decides anything about meshes, spectra,
//! descriptors or libraries: every function converts its arguments, calls one library
//! function and converts the result. The public Python API (docstrings, defaults, scipy
//! matrices, the `Hit` type) is the pure-Python package `heatseek` in `python/`, which
//! calls these functions.

use std::path::PathBuf;

use heatseek_mesh::TriMesh;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;

mod eval;
mod library;
mod spectra;

pyo3::create_exception!(
    _heatseek,
    HeatseekError,
    PyException,
    "Base class of every error heatseek raises."
);
pyo3::create_exception!(
    _heatseek,
    MeshError,
    HeatseekError,
    "A mesh file or mesh arrays that cannot be used (the message names the file, or \
     `<arrays>`, and the line or element at fault)."
);
pyo3::create_exception!(
    _heatseek,
    SpectralError,
    HeatseekError,
    "The eigensolver or the descriptors failed on a mesh (the message names the component)."
);
pyo3::create_exception!(
    _heatseek,
    LibraryError,
    HeatseekError,
    "A library (index file) could not be built, opened, queried or changed."
);
pyo3::create_exception!(
    _heatseek,
    LockError,
    LibraryError,
    "Another writer holds the library's lock (with wait=False), or the library changed \
     on disk under a writer."
);
pyo3::create_exception!(
    _heatseek,
    EvalError,
    HeatseekError,
    "The retrieval benchmark could not run."
);

/// `e`'s message as an exception of type `T`.
pub(crate) fn err<T: pyo3::PyTypeInfo>(e: impl std::fmt::Display) -> PyErr {
    PyErr::new::<T, _>(e.to_string())
}

/// Where in-memory meshes say they come from in error messages.
const ARRAYS: &str = "<arrays>";

/// (n, 3) float64 and (m, 3) int64 arrays as a [`TriMesh`], taken as they are (no repair),
/// after the mesh crate's validation (finite coordinates, indices in range, at least one
/// face), so that every later step sees a mesh it accepts and messages are the crate's.
pub(crate) fn mesh_from_arrays(
    v: &PyReadonlyArray2<'_, f64>,
    f: &PyReadonlyArray2<'_, i64>,
) -> PyResult<TriMesh> {
    let v = v.as_array();
    let f = f.as_array();
    if v.ncols() != 3 {
        return Err(err::<MeshError>(format!(
            "{ARRAYS}: V must have shape (n, 3), not {:?}",
            v.shape()
        )));
    }
    if f.ncols() != 3 {
        return Err(err::<MeshError>(format!(
            "{ARRAYS}: F must have shape (m, 3) (triangles), not {:?}",
            f.shape()
        )));
    }
    let positions: Vec<[f64; 3]> = v.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect();
    let n = positions.len();
    let mut faces = Vec::with_capacity(f.nrows());
    for (i, r) in f.rows().into_iter().enumerate() {
        let mut t = [0u32; 3];
        for j in 0..3 {
            let x = r[j];
            if x < 0 || x as u64 >= n as u64 {
                return Err(err::<MeshError>(format!(
                    "{ARRAYS}: face {i}: face index {x} out of range (V has {n} vertices)"
                )));
            }
            t[j] = x as u32;
        }
        faces.push(t);
    }
    let mesh = TriMesh::new(positions, faces);
    heatseek_mesh::clean(mesh.clone()).map_err(|e| err::<MeshError>(e.with_path(ARRAYS)))?;
    Ok(mesh)
}

/// A mesh as (V float64 (n, 3), F int64 (m, 3)) numpy arrays.
#[allow(clippy::type_complexity)]
pub(crate) fn mesh_to_arrays<'py>(
    py: Python<'py>,
    mesh: &TriMesh,
) -> (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<i64>>) {
    let v: Vec<f64> = mesh.positions.iter().flatten().copied().collect();
    let f: Vec<i64> = mesh.faces.iter().flatten().map(|&x| x as i64).collect();
    let v = Array2::from_shape_vec((mesh.vertex_count(), 3), v).expect("n × 3");
    let f = Array2::from_shape_vec((mesh.face_count(), 3), f).expect("m × 3");
    (v.into_pyarray(py), f.into_pyarray(py))
}

/// read_mesh(path) -> (V, F): load, validate and repair a mesh file.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn read_mesh<'py>(
    py: Python<'py>,
    path: PathBuf,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<i64>>)> {
    let (mesh, _report) = py
        .detach(|| heatseek_mesh::load(&path))
        .map_err(err::<MeshError>)?;
    Ok(mesh_to_arrays(py, &mesh))
}

/// read_shape(path) -> (V, F): as `read_mesh`, but a file that declares no faces (.xyz,
/// vertex-only PLY / OBJ, an OFF with 0 faces) is read as a point cloud, as `heatseek index`
/// reads it: F is then (0, 3) and V the cleaned points.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn read_shape<'py>(
    py: Python<'py>,
    path: PathBuf,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<i64>>)> {
    let (shape, _report) = py
        .detach(|| heatseek_mesh::load_shape(&path))
        .map_err(err::<MeshError>)?;
    let mesh = match shape {
        heatseek_mesh::Shape::Mesh(mesh) => mesh,
        heatseek_mesh::Shape::Cloud(cloud) => TriMesh::new(cloud.positions, Vec::new()),
    };
    Ok(mesh_to_arrays(py, &mesh))
}

/// write_mesh(path, V, F, colors=None, binary=True): write OBJ, OFF, PLY or STL by extension.
#[pyfunction]
#[pyo3(signature = (path, v, f, colors=None, binary=true))]
fn write_mesh(
    py: Python<'_>,
    path: PathBuf,
    v: PyReadonlyArray2<'_, f64>,
    f: PyReadonlyArray2<'_, i64>,
    colors: Option<PyReadonlyArray2<'_, u8>>,
    binary: bool,
) -> PyResult<()> {
    use heatseek_mesh::io::{write, write_ply, Format, PlyExtras};
    let mesh = mesh_from_arrays(&v, &f)?;
    let format = Format::from_extension(&path).ok_or_else(|| {
        err::<PyValueError>(format!(
            "{}: unknown mesh format (expected .obj, .off, .ply or .stl)",
            path.display()
        ))
    })?;
    let colors: Option<Vec<[u8; 3]>> = match colors {
        None => None,
        Some(c) => {
            let c = c.as_array();
            if c.ncols() != 3 || c.nrows() != mesh.vertex_count() {
                return Err(err::<PyValueError>(format!(
                    "colors must have shape ({}, 3) (one RGB per vertex), not {:?}",
                    mesh.vertex_count(),
                    c.shape()
                )));
            }
            if format != Format::Ply {
                return Err(err::<PyValueError>(format!(
                    "{}: vertex colours are written to .ply files only",
                    path.display()
                )));
            }
            Some(c.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect())
        }
    };
    let res = py.detach(|| match (&colors, format) {
        (_, Format::Ply) => {
            let extras = PlyExtras {
                colors: colors.as_deref(),
                properties: &[],
            };
            write_ply(&path, &mesh, &extras, binary)
        }
        _ => write(&path, &mesh, format),
    });
    res.map_err(|e| err::<MeshError>(format!("{}: cannot write: {e}", path.display())))
}

/// 1-D float64 numpy array from a Vec.
pub(crate) fn vec1<T: numpy::Element>(py: Python<'_>, v: Vec<T>) -> Bound<'_, PyArray1<T>> {
    v.into_pyarray(py)
}

/// The extension module.
#[pymodule]
fn _heatseek(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("HeatseekError", py.get_type::<HeatseekError>())?;
    m.add("MeshError", py.get_type::<MeshError>())?;
    m.add("SpectralError", py.get_type::<SpectralError>())?;
    m.add("LibraryError", py.get_type::<LibraryError>())?;
    m.add("LockError", py.get_type::<LockError>())?;
    m.add("EvalError", py.get_type::<EvalError>())?;
    m.add_function(wrap_pyfunction!(read_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(read_shape, m)?)?;
    m.add_function(wrap_pyfunction!(write_mesh, m)?)?;
    spectra::register(m)?;
    library::register(m)?;
    eval::register(m)?;
    Ok(())
}
