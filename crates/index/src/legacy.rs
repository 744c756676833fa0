//! Index files of formats 6 to 9, read into the current types so they answer as they did.
//! Formats 6 and 7 are the layout before the partial views (no `IndexParams::views`,
//! `ShapeRecord::views` or boundaries); format 8 has the disc views but not the plane views
//! (`ViewParams::plane_fraction`, `ShapeRecord::plane_views`); format 9 has both but not the
//! local bags' weight cap (`LocalParams::weight_cap`, read as 0: weights uncapped, as those
//! files' local bags were made). Bincode writes a struct as its fields one after another, so
//! a format-8 record is a format-7 record followed by what format 8 added.

use heatseek_descriptor::{LocalParams, Params, SiHksParams, SpectrumParams};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::{
    Distance, FormatError, Index, IndexParams, LocalBags, PartBag, ShapeRecord, Skipped,
    ViewParams, Vocabulary, INDEX_FORMAT,
};

/// Decodes `bytes` in the layout of the format version their header claims: formats 6 to 9
/// through the types below, converted to the current ones; anything else (the current
/// format, or a header too short or damaged to say) as the current format, whose decoder
/// names the problem. Versions before 6 reach the decoder of formats 6 and 7, which refuses
/// them as too old.
pub(crate) fn decode(bytes: &[u8]) -> Result<(Index, u32), FormatError> {
    fn old<T: DeserializeOwned + Into<Index>>(bytes: &[u8]) -> Result<(Index, u32), FormatError> {
        crate::format::decode::<T>(&INDEX_FORMAT, bytes).map(|(i, v)| (i.into(), v))
    }
    match crate::format::version_of(&INDEX_FORMAT, bytes) {
        Some(v) if v < 8 => old::<IndexV7>(bytes),
        Some(8) => old::<IndexV8>(bytes),
        Some(9) => old::<IndexV9>(bytes),
        _ => crate::format::decode::<Index>(&INDEX_FORMAT, bytes),
    }
}

/// The local signature's parameters before format 10: times only.
#[derive(Serialize, Deserialize)]
struct LocalParamsV9 {
    times: Vec<f64>,
}

/// The descriptor parameters before format 10.
#[derive(Serialize, Deserialize)]
struct ParamsV9 {
    spectrum: SpectrumParams,
    sihks: SiHksParams,
    local: LocalParamsV9,
}

impl From<ParamsV9> for Params {
    fn from(p: ParamsV9) -> Params {
        Params {
            spectrum: p.spectrum,
            sihks: p.sihks,
            local: LocalParams {
                times: p.local.times,
                weight_cap: 0.0,
            },
        }
    }
}

fn params_v9(p: &Params) -> ParamsV9 {
    ParamsV9 {
        spectrum: p.spectrum.clone(),
        sihks: p.sihks.clone(),
        local: LocalParamsV9 {
            times: p.local.times.clone(),
        },
    }
}

#[derive(Serialize, Deserialize)]
struct IndexParamsV7 {
    descriptor: ParamsV9,
    vocab_size: usize,
    sample_cap: usize,
    seed: u64,
    distance: Distance,
    scale_range: (f64, f64),
    part_matching: bool,
    standardise: bool,
}

#[derive(Serialize, Deserialize)]
struct ShapeRecordV7 {
    id: u32,
    path: String,
    class: String,
    vertices: u32,
    faces: u32,
    components: u32,
    bag: Vec<f32>,
    parts: Vec<PartBag>,
    local: Option<LocalBags>,
    band: (f64, f64),
    fits_window: bool,
    content_hash: String,
}

#[derive(Serialize, Deserialize)]
struct IndexV7 {
    params: IndexParamsV7,
    vocabulary: Vocabulary,
    local_vocabulary: Option<Vocabulary>,
    shapes: Vec<ShapeRecordV7>,
    skipped: Vec<Skipped>,
    idf: Vec<f32>,
}

/// Format 8's view parameters: disc views only.
#[derive(Serialize, Deserialize)]
struct ViewParamsV8 {
    count: u32,
    fraction: f64,
}

#[derive(Serialize, Deserialize)]
struct IndexParamsV8 {
    before: IndexParamsV7,
    views: ViewParamsV8,
}

#[derive(Serialize, Deserialize)]
struct ShapeRecordV8 {
    before: ShapeRecordV7,
    views: Vec<Vec<f32>>,
    open_boundary: f32,
}

#[derive(Serialize, Deserialize)]
struct IndexV8 {
    params: IndexParamsV8,
    vocabulary: Vocabulary,
    local_vocabulary: Option<Vocabulary>,
    shapes: Vec<ShapeRecordV8>,
    skipped: Vec<Skipped>,
    idf: Vec<f32>,
}

#[derive(Serialize, Deserialize)]
struct IndexParamsV9 {
    before: IndexParamsV7,
    views: ViewParams,
}

/// Format 9: the current layout with [`ParamsV9`] inside the parameters.
#[derive(Serialize, Deserialize)]
struct IndexV9 {
    params: IndexParamsV9,
    vocabulary: Vocabulary,
    local_vocabulary: Option<Vocabulary>,
    shapes: Vec<ShapeRecord>,
    skipped: Vec<Skipped>,
    idf: Vec<f32>,
}

fn params_from(p: IndexParamsV7, views: ViewParams) -> IndexParams {
    IndexParams {
        descriptor: p.descriptor.into(),
        vocab_size: p.vocab_size,
        sample_cap: p.sample_cap,
        seed: p.seed,
        distance: p.distance,
        scale_range: p.scale_range,
        part_matching: p.part_matching,
        standardise: p.standardise,
        views,
    }
}

fn record_from(s: ShapeRecordV7, views: Vec<Vec<f32>>, open_boundary: f32) -> ShapeRecord {
    ShapeRecord {
        id: s.id,
        path: s.path,
        class: s.class,
        vertices: s.vertices,
        faces: s.faces,
        components: s.components,
        bag: s.bag,
        parts: s.parts,
        local: s.local,
        band: s.band,
        fits_window: s.fits_window,
        content_hash: s.content_hash,
        views,
        plane_views: Vec::new(),
        open_boundary,
    }
}

impl From<IndexV7> for Index {
    fn from(i: IndexV7) -> Index {
        Index {
            params: params_from(i.params, ViewParams::NONE),
            vocabulary: i.vocabulary,
            local_vocabulary: i.local_vocabulary,
            shapes: i
                .shapes
                .into_iter()
                .map(|s| record_from(s, Vec::new(), 0.0))
                .collect(),
            skipped: i.skipped,
            idf: i.idf,
        }
    }
}

impl From<IndexV8> for Index {
    fn from(i: IndexV8) -> Index {
        let v = i.params.views;
        let views = ViewParams {
            count: v.count,
            fraction: v.fraction,
            plane_fraction: 0.0,
        };
        Index {
            params: params_from(i.params.before, views),
            vocabulary: i.vocabulary,
            local_vocabulary: i.local_vocabulary,
            shapes: i
                .shapes
                .into_iter()
                .map(|s| record_from(s.before, s.views, s.open_boundary))
                .collect(),
            skipped: i.skipped,
            idf: i.idf,
        }
    }
}

impl From<IndexV9> for Index {
    fn from(i: IndexV9) -> Index {
        Index {
            params: params_from(i.params.before, i.params.views),
            vocabulary: i.vocabulary,
            local_vocabulary: i.local_vocabulary,
            shapes: i.shapes,
            skipped: i.skipped,
            idf: i.idf,
        }
    }
}

fn params_v7(p: &IndexParams) -> IndexParamsV7 {
    IndexParamsV7 {
        descriptor: params_v9(&p.descriptor),
        vocab_size: p.vocab_size,
        sample_cap: p.sample_cap,
        seed: p.seed,
        distance: p.distance,
        scale_range: p.scale_range,
        part_matching: p.part_matching,
        standardise: p.standardise,
    }
}

fn record_v7(s: &ShapeRecord) -> ShapeRecordV7 {
    ShapeRecordV7 {
        id: s.id,
        path: s.path.clone(),
        class: s.class.clone(),
        vertices: s.vertices,
        faces: s.faces,
        components: s.components,
        bag: s.bag.clone(),
        parts: s.parts.clone(),
        local: s.local.clone(),
        band: s.band,
        fits_window: s.fits_window,
        content_hash: s.content_hash.clone(),
    }
}

fn encode_as<T: Serialize>(version: u32, body: &T) -> Result<Vec<u8>, String> {
    let kind = crate::format::Kind {
        version,
        ..INDEX_FORMAT
    };
    crate::format::encode(&kind, body)
}

/// The bytes a build of format `version` (6 or 7) would have written for `index` (its
/// views and boundaries dropped): for tests of reading old files.
#[doc(hidden)]
pub fn encode_before_views(index: &Index, version: u32) -> Result<Vec<u8>, String> {
    let old = IndexV7 {
        params: params_v7(&index.params),
        vocabulary: index.vocabulary.clone(),
        local_vocabulary: index.local_vocabulary.clone(),
        shapes: index.shapes.iter().map(record_v7).collect(),
        skipped: index.skipped.clone(),
        idf: index.idf.clone(),
    };
    encode_as(version, &old)
}

/// The bytes a build of format 8 would have written for `index` (its plane views and
/// plane fraction dropped): for tests of reading old files.
#[doc(hidden)]
pub fn encode_before_planes(index: &Index) -> Result<Vec<u8>, String> {
    let p = &index.params;
    let old = IndexV8 {
        params: IndexParamsV8 {
            before: params_v7(p),
            views: ViewParamsV8 {
                count: p.views.count,
                fraction: p.views.fraction,
            },
        },
        vocabulary: index.vocabulary.clone(),
        local_vocabulary: index.local_vocabulary.clone(),
        shapes: index
            .shapes
            .iter()
            .map(|s| ShapeRecordV8 {
                before: record_v7(s),
                views: s.views.clone(),
                open_boundary: s.open_boundary,
            })
            .collect(),
        skipped: index.skipped.clone(),
        idf: index.idf.clone(),
    };
    encode_as(8, &old)
}

/// The bytes a build of format 9 would have written for `index` (its local weight cap
/// dropped): for tests of reading old files.
#[doc(hidden)]
pub fn encode_before_weight_cap(index: &Index) -> Result<Vec<u8>, String> {
    let old = IndexV9 {
        params: IndexParamsV9 {
            before: params_v7(&index.params),
            views: index.params.views,
        },
        vocabulary: index.vocabulary.clone(),
        local_vocabulary: index.local_vocabulary.clone(),
        shapes: index.shapes.clone(),
        skipped: index.skipped.clone(),
        idf: index.idf.clone(),
    };
    encode_as(9, &old)
}
