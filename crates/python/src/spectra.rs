//! Laplacian, eigenpairs, HKS, SI-HKS and the τ-window functions: heatseek-spectral and
//! heatseek-descriptor, with numpy arrays.

use heatseek_descriptor::{
    Derivative, HksParams, ShapeSpectrum, SiHksParams, SpectrumParams, TauWindow,
};
use heatseek_spectral::{EigOptions, MassKind};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{err, mesh_from_arrays, vec1, SpectralError};

pub(crate) fn parse_mass(mass: &str) -> PyResult<MassKind> {
    match mass.to_ascii_lowercase().as_str() {
        "barycentric" => Ok(MassKind::Barycentric),
        "voronoi" => Ok(MassKind::Voronoi),
        other => Err(err::<PyValueError>(format!(
            "unknown mass {other:?}: use \"barycentric\" or \"voronoi\""
        ))),
    }
}

/// A column-major n × k slice as an (n, k) numpy array.
fn col_major<'py>(py: Python<'py>, data: &[f64], n: usize, k: usize) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((n, k), |(i, j)| data[j * n + i]).into_pyarray(py)
}

/// Row-major n × d f32 values as an (n, d) numpy array.
fn row_major_f32(py: Python<'_>, data: Vec<f32>, n: usize, d: usize) -> Bound<'_, PyArray2<f32>> {
    Array2::from_shape_vec((n, d), data)
        .expect("n × d")
        .into_pyarray(py)
}

/// laplacian(V, F, mass) -> (indptr, indices, data, n, mass): W as CSC parts and A's diagonal.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn laplacian<'py>(
    py: Python<'py>,
    v: PyReadonlyArray2<'py, f64>,
    f: PyReadonlyArray2<'py, i64>,
    mass: &str,
) -> PyResult<(
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<f64>>,
    usize,
    Bound<'py, PyArray1<f64>>,
)> {
    let kind = parse_mass(mass)?;
    let mesh = mesh_from_arrays(&v, &f)?;
    let lap = py.detach(|| heatseek_spectral::laplacian(&mesh, kind));
    let w = lap.stiffness.to_csc();
    let indptr: Vec<i64> = w.indptr().raw_storage().iter().map(|&x| x as i64).collect();
    let indices: Vec<i64> = w.indices().iter().map(|&x| x as i64).collect();
    let data = w.data().to_vec();
    Ok((
        vec1(py, indptr),
        vec1(py, indices),
        vec1(py, data),
        lap.len(),
        vec1(py, lap.mass),
    ))
}

/// eigs_whole(V, F, k, mass) -> (evals, evecs): the plain problem W φ = λ A φ of the whole mesh.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn eigs_whole<'py>(
    py: Python<'py>,
    v: PyReadonlyArray2<'py, f64>,
    f: PyReadonlyArray2<'py, i64>,
    k: usize,
    mass: &str,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>)> {
    let kind = parse_mass(mass)?;
    let mesh = mesh_from_arrays(&v, &f)?;
    let ep = py
        .detach(|| {
            let lap = heatseek_spectral::laplacian(&mesh, kind);
            heatseek_spectral::eigs(&lap, k, &EigOptions::default())
        })
        .map_err(err::<SpectralError>)?;
    let n = ep.vectors.nrows();
    let kk = ep.vectors.ncols();
    let vecs = Array2::from_shape_fn((n, kk), |(i, j)| ep.vectors[(i, j)]).into_pyarray(py);
    Ok((vec1(py, ep.values), vecs))
}

/// The eigenpairs of a mesh, one set per connected component, as the descriptors use them.
#[pyclass(module = "heatseek", frozen)]
pub struct Spectrum {
    pub(crate) inner: ShapeSpectrum,
}

#[pymethods]
impl Spectrum {
    /// Number of vertices of the mesh.
    #[getter]
    fn n_vertices(&self) -> usize {
        self.inner.n_vertices
    }

    /// Lumped mass (area) of every vertex, shape (n,).
    #[getter]
    fn vertex_area<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec1(py, self.inner.vertex_area.clone())
    }

    /// One dict per connected component: vertices, evals, evecs, area, too_small.
    #[getter]
    fn components<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.inner
            .components
            .iter()
            .map(|c| {
                let d = PyDict::new(py);
                let verts: Vec<i64> = c.vertices.iter().map(|&x| x as i64).collect();
                d.set_item("vertices", vec1(py, verts))?;
                d.set_item("evals", vec1(py, c.values.clone()))?;
                d.set_item("evecs", col_major(py, &c.vectors, c.vertices.len(), c.k()))?;
                d.set_item("area", c.area)?;
                d.set_item("too_small", c.too_small)?;
                Ok(d)
            })
            .collect()
    }

    /// (evals (K,), evecs (n, K), component (K,)): every component's pairs side by side.
    #[allow(clippy::type_complexity)]
    fn dense<'py>(
        &self,
        py: Python<'py>,
    ) -> (
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<i64>>,
    ) {
        let s = &self.inner;
        let total = s.total_pairs();
        let mut values = Vec::with_capacity(total);
        let mut comp = Vec::with_capacity(total);
        let mut vecs = Array2::<f64>::zeros((s.n_vertices, total));
        let mut col = 0;
        for (ci, c) in s.components.iter().enumerate() {
            let nc = c.vertices.len();
            for j in 0..c.k() {
                for (i, &vtx) in c.vertices.iter().enumerate() {
                    vecs[(vtx as usize, col)] = c.vectors[j * nc + i];
                }
                values.push(c.values[j]);
                comp.push(ci as i64);
                col += 1;
            }
        }
        (vec1(py, values), vecs.into_pyarray(py), vec1(py, comp))
    }

    fn __repr__(&self) -> String {
        let s = &self.inner;
        format!(
            "<heatseek.Spectrum: {} vertices, {} component(s), {} eigenpairs>",
            s.n_vertices,
            s.components.len(),
            s.total_pairs()
        )
    }
}

/// spectrum(V, F, k, mass, per_component, min_component_vertices) -> Spectrum
#[pyfunction]
fn spectrum(
    py: Python<'_>,
    v: PyReadonlyArray2<'_, f64>,
    f: PyReadonlyArray2<'_, i64>,
    k: usize,
    mass: &str,
    per_component: bool,
    min_component_vertices: usize,
) -> PyResult<Spectrum> {
    let params = SpectrumParams {
        k,
        mass: parse_mass(mass)?,
        per_component,
        min_component_vertices,
        ..SpectrumParams::default()
    };
    let mesh = mesh_from_arrays(&v, &f)?;
    let inner = py
        .detach(|| heatseek_descriptor::spectrum(&mesh, &params))
        .map_err(err::<SpectralError>)?;
    Ok(Spectrum { inner })
}

/// hks(spectrum, times) -> (n, len(times)) float32
#[pyfunction]
fn hks<'py>(py: Python<'py>, s: &Spectrum, times: Vec<f64>) -> Bound<'py, PyArray2<f32>> {
    let params = HksParams { times };
    let d = py.detach(|| heatseek_descriptor::hks(&s.inner, &params));
    let n = d.len();
    row_major_f32(py, d.values, n, d.dim)
}

/// log_spaced_times(window, alpha, count) -> times: `count` times log-spaced over the window.
#[pyfunction]
fn log_spaced_times(window: (f64, f64, f64), alpha: f64, count: usize) -> PyResult<Vec<f64>> {
    Ok(HksParams::log_spaced(&window_of(window)?, alpha, count).times)
}

pub(crate) fn sihks_params(
    window: (f64, f64, f64),
    alpha: f64,
    first_bin: usize,
    bins: usize,
    area_normalised: bool,
    finite_difference: bool,
) -> PyResult<SiHksParams> {
    let w = window_of(window)?;
    if !(alpha > 1.0 && alpha.is_finite()) {
        return Err(err::<PyValueError>(format!(
            "alpha must be a finite number > 1, not {alpha}"
        )));
    }
    let params = SiHksParams {
        alpha,
        window: w,
        first_bin,
        bins,
        derivative: if finite_difference {
            Derivative::FiniteDifference
        } else {
            Derivative::Analytic
        },
        area_normalised,
    };
    params.check().map_err(err::<PyValueError>)?;
    Ok(params)
}

/// A (min, max, step) tuple as a window, refused when it has fewer than 2 samples.
pub(crate) fn window_of((min, max, step): (f64, f64, f64)) -> PyResult<TauWindow> {
    let w = TauWindow { min, max, step };
    if !(min.is_finite() && max.is_finite() && max > min && step > 0.0) || w.len() < 2 {
        return Err(err::<PyValueError>(format!(
            "window {min}..{max} step {step} is empty (need min < max, step > 0)"
        )));
    }
    Ok(w)
}

fn window_tuple(w: &TauWindow) -> (f64, f64, f64) {
    (w.min, w.max, w.step)
}

/// sihks(spectrum, window, alpha, first_bin, bins, area_normalised, finite_difference)
/// -> (D (n, bins) float32, valid (n,) bool)
#[pyfunction]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn sihks<'py>(
    py: Python<'py>,
    s: &Spectrum,
    window: (f64, f64, f64),
    alpha: f64,
    first_bin: usize,
    bins: usize,
    area_normalised: bool,
    finite_difference: bool,
) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<bool>>)> {
    let params = sihks_params(
        window,
        alpha,
        first_bin,
        bins,
        area_normalised,
        finite_difference,
    )?;
    let d = py.detach(|| heatseek_descriptor::sihks(&s.inner, &params));
    let n = d.len();
    Ok((row_major_f32(py, d.values, n, d.dim), vec1(py, d.valid)))
}

/// sihks_band(spectrum, alpha, area_normalised) -> (lo, hi): the informative τ band.
#[pyfunction]
fn sihks_band(s: &Spectrum, alpha: f64, area_normalised: bool) -> (f64, f64) {
    let params = SiHksParams {
        alpha,
        area_normalised,
        ..SiHksParams::default()
    };
    heatseek_descriptor::sihks_band(&s.inner, &params)
}

/// weyl_band(area, k) -> (lo, hi): the band estimated from the area alone.
#[pyfunction]
fn weyl_band(area: f64, k: usize) -> (f64, f64) {
    heatseek_descriptor::weyl_band(area, k)
}

/// choose_window(bands, scale_range, step) -> (min, max, step)
#[pyfunction]
fn choose_window(
    bands: Vec<(f64, f64)>,
    scale_range: (f64, f64),
    step: f64,
) -> PyResult<(f64, f64, f64)> {
    if !(step > 0.0 && step.is_finite()) {
        return Err(err::<PyValueError>(format!("step must be > 0, not {step}")));
    }
    Ok(window_tuple(&heatseek_descriptor::choose_window(
        &bands,
        scale_range,
        step,
    )))
}

/// window_fit(band, window, scale_range) -> dict(fits, suggested_scale, room_below, room_above)
#[pyfunction]
fn window_fit<'py>(
    py: Python<'py>,
    band: (f64, f64),
    window: (f64, f64, f64),
    scale_range: (f64, f64),
) -> PyResult<Bound<'py, PyDict>> {
    let fit = heatseek_descriptor::window_fit(band, &window_of(window)?, scale_range);
    let d = PyDict::new(py);
    d.set_item("fits", fit.fits)?;
    d.set_item("suggested_scale", fit.suggested_scale)?;
    d.set_item("room_below", fit.room_below)?;
    d.set_item("room_above", fit.room_above)?;
    Ok(d)
}

/// placement(band, window) -> (exponent, fits)
#[pyfunction]
fn placement(band: (f64, f64), window: (f64, f64, f64)) -> PyResult<(i32, bool)> {
    let p = heatseek_descriptor::placement(band, &window_of(window)?);
    Ok((p.exponent, p.fits))
}

/// The windows the crates define: (default absolute-time, area-normalised), and the margin.
#[pyfunction]
fn windows() -> ((f64, f64, f64), (f64, f64, f64), f64) {
    (
        window_tuple(&TauWindow::default()),
        window_tuple(&TauWindow::AREA_NORMALISED),
        heatseek_descriptor::WINDOW_MARGIN,
    )
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Spectrum>()?;
    m.add_function(wrap_pyfunction!(laplacian, m)?)?;
    m.add_function(wrap_pyfunction!(eigs_whole, m)?)?;
    m.add_function(wrap_pyfunction!(spectrum, m)?)?;
    m.add_function(wrap_pyfunction!(hks, m)?)?;
    m.add_function(wrap_pyfunction!(log_spaced_times, m)?)?;
    m.add_function(wrap_pyfunction!(sihks, m)?)?;
    m.add_function(wrap_pyfunction!(sihks_band, m)?)?;
    m.add_function(wrap_pyfunction!(weyl_band, m)?)?;
    m.add_function(wrap_pyfunction!(choose_window, m)?)?;
    m.add_function(wrap_pyfunction!(window_fit, m)?)?;
    m.add_function(wrap_pyfunction!(placement, m)?)?;
    m.add_function(wrap_pyfunction!(windows, m)?)?;
    Ok(())
}
