//! The library's τ window before any eigensolve: each shape's Weyl band estimate
//! (pass 0) and the window chosen from them, or the fixed one of area-normalised time.

use heatseek_descriptor::{choose_window, weyl_band, TauWindow};
use heatseek_index::IndexParams;
use heatseek_mesh::{Shape, TriMesh};

use crate::{Scanned, WEYL_SLACK, WINDOW_SNAP};

/// Weyl band estimate of a shape: union over the components the spectrum would describe
/// (after the refinement of coarse components, without their noise; a point cloud's
/// parts and areas from its local triangulations, [`heatseek_descriptor::surface`]).
/// Without the fairing step: it moves no vertex between parts and barely changes an area
/// (in area-normalised time areas do not enter at all), and pass 1 fairs the shape anyway.
pub(crate) fn weyl_estimate(shape: &Shape, labels: &[u32], params: &IndexParams) -> (f64, f64) {
    let sp = &heatseek_descriptor::SpectrumParams {
        fairing: 0.0,
        ..params.descriptor.spectrum.clone()
    };
    let normalised = params.descriptor.sihks.area_normalised;
    let Ok(surf) = heatseek_descriptor::surface(shape, sp) else {
        return (f64::NAN, f64::NAN); // pass 1 reports why
    };
    let noise = &surf.noise;
    // `noise` is numbered as `connected_components` numbers the refined mesh (the same
    // as `labels` for an unrefined one).
    let relabelled;
    let (mesh, labels): (&TriMesh, &[u32]) = match &surf.mesh {
        std::borrow::Cow::Borrowed(m) if labels.len() == m.vertex_count() => (m, labels),
        m => {
            relabelled = heatseek_mesh::connected_components(m).labels;
            (m, &relabelled)
        }
    };
    let ncomp = labels.iter().map(|l| *l as usize + 1).max().unwrap_or(0);
    let (mut count, mut area) = (vec![0usize; ncomp], vec![0.0f64; ncomp]);
    for l in labels {
        count[*l as usize] += 1;
    }
    for f in 0..mesh.face_count() {
        let c = labels[mesh.faces[f][0] as usize] as usize;
        area[c] += surf.face_area(f);
    }
    for (c, n) in noise.iter().zip(count.iter_mut()) {
        if *c {
            *n = 0;
        }
    }
    let parts: Vec<(usize, f64)> = if sp.per_component {
        count.into_iter().zip(area).collect()
    } else {
        vec![(
            mesh.vertex_count(),
            (0..mesh.face_count()).map(|f| surf.face_area(f)).sum(),
        )]
    };
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (n, a) in parts {
        if n < sp.min_component_vertices.max(3) || (a.is_nan() || a <= 0.0) {
            continue;
        }
        // Area-normalised SI-HKS measures time in units of the part's area.
        let a = if normalised { 1.0 } else { a };
        let (l, h) = weyl_band(a, sp.k.min(n));
        if l.is_finite() && h.is_finite() {
            lo = lo.min(l);
            hi = hi.max(h);
        }
    }
    if lo.is_finite() {
        (lo, hi)
    } else {
        (f64::NAN, f64::NAN)
    }
}

/// The library's τ window for `scanned` (pass 0's shapes, in file order): `tau` when
/// given (source "given"); in area-normalised time the parameters' own window
/// ("area-normalised"); else [`window_from_weyl`] of their Weyl bands ("weyl").
pub fn library_window(
    scanned: &[Scanned],
    params: &IndexParams,
    tau: Option<TauWindow>,
) -> (TauWindow, &'static str) {
    match tau {
        Some(w) => (w, "given"),
        // In units of each part's area nothing moves along τ with scale, so the window
        // is a fixed choice of times, not one fitted to the library.
        None if params.descriptor.sihks.area_normalised => (
            heatseek_descriptor::area_normalised_window(
                params.descriptor.spectrum.k,
                params.descriptor.sihks.window.step,
            ),
            "area-normalised",
        ),
        None => {
            let bands: Vec<(f64, f64)> = scanned.iter().map(|s| s.weyl).collect();
            (window_from_weyl(&bands, params), "weyl")
        }
    }
}

/// The window for a library from its Weyl band estimates (see the crate docs).
pub fn window_from_weyl(bands: &[(f64, f64)], params: &IndexParams) -> TauWindow {
    let step = params.descriptor.sihks.window.step;
    let widened: Vec<(f64, f64)> = bands
        .iter()
        .map(|(a, b)| (a - WEYL_SLACK, b + WEYL_SLACK))
        .collect();
    let w = choose_window(&widened, params.window_scale_range(), step);
    TauWindow {
        min: (w.min / WINDOW_SNAP).floor() * WINDOW_SNAP,
        max: (w.max / WINDOW_SNAP).ceil() * WINDOW_SNAP,
        step: w.step,
    }
}
