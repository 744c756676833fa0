//! The JSON shapes of answers, shared by every front end (the CLI's `query --json` and
//! `info --json`, the HTTP service), so each prints the same object for the same answer.

use heatseek_descriptor::placement;
use heatseek_index::{Index, ShapeRecord, INDEX_FORMAT};
use serde_json::{json, Value};

use crate::QueryResult;

/// One answered query as one JSON object (one line of `heatseek query --json`): the query
/// label, `ok: true`, distance, timings per stage, band, `rescaled_by` ("2^k" or null),
/// `rescale_exponent`, hits, notes, warnings.
pub fn query_json(query: &str, r: &QueryResult) -> Value {
    json!({
        "query": query,
        "ok": true,
        "distance": r.distance,
        "timings": r.timings,
        "band": r.band,
        "rescaled_by": (r.rescaled_by != 0).then(|| format!("2^{}", r.rescaled_by)),
        "rescale_exponent": r.rescaled_by,
        "hits": r.hits,
        "notes": r.notes,
        "warnings": r.warnings,
    })
}

/// A failed query as one JSON object: the query label, `ok: false`, the error message.
pub fn query_error_json(query: &str, error: &str) -> Value {
    json!({ "query": query, "ok": false, "error": error })
}

/// One shape's metadata (id, path, class, counts, band, whether it fits the window and the
/// rescale exponent its band would get).
pub fn shape_json(index: &Index, s: &ShapeRecord) -> Value {
    json!({
        "id": s.id,
        "path": s.path,
        "class": s.class,
        "vertices": s.vertices,
        "faces": s.faces,
        "components": s.components,
        "parts": s.parts.len(),
        "band": s.band,
        "fits_window": s.fits_window,
        "rescaled_by": placement(s.band, &index.params.descriptor.sihks.window).exponent,
    })
}

/// What `heatseek info --json` prints for a library (`library` is how to name it): format
/// version, parameters, vocabulary, shape count, counts per class, shapes outside the τ
/// window, skipped files; with `shapes`, also `shape_list` ([`shape_json`] per shape).
pub fn library_json(library: &str, index: &Index, shapes: bool) -> Value {
    let out_of_window: Vec<&str> = index
        .shapes
        .iter()
        .filter(|s| !s.fits_window)
        .map(|s| s.path.as_str())
        .collect();
    let mut v = json!({
        "library": library,
        "format_version": INDEX_FORMAT.version,
        "params": index.params,
        "vocabulary": {
            "words": index.vocabulary.len(),
            "dim": index.vocabulary.dim,
            "sigma": index.vocabulary.sigma,
            "iterations": index.vocabulary.iterations,
            "converged": index.vocabulary.converged,
        },
        "shapes": index.shapes.len(),
        "classes": index.class_counts().into_iter().collect::<std::collections::BTreeMap<_, _>>(),
        "out_of_window": out_of_window,
        "skipped": index.skipped,
    });
    if shapes {
        v["shape_list"] = Value::Array(index.shapes.iter().map(|s| shape_json(index, s)).collect());
    }
    v
}
