//! Index files of format 6 and 7, before the partial views: the same layout less
//! `IndexParams::views` and `ShapeRecord::views`. Read into the current types with no
//! views, so they answer as they did.

use heatseek_descriptor::Params;
use serde::{Deserialize, Serialize};

use crate::{
    Distance, Index, IndexParams, LocalBags, PartBag, ShapeRecord, Skipped, ViewParams, Vocabulary,
    INDEX_FORMAT,
};

/// Whether `bytes` are an index file older than format 8 (a header too short or damaged
/// to say is left to the current decoder, which names the problem).
pub(crate) fn is_before_views(bytes: &[u8]) -> bool {
    bytes.len() >= 12
        && bytes[..8] == INDEX_FORMAT.magic
        && u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) < 8
}

#[derive(Serialize, Deserialize)]
struct IndexParamsV7 {
    descriptor: Params,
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
pub(crate) struct IndexV7 {
    params: IndexParamsV7,
    vocabulary: Vocabulary,
    local_vocabulary: Option<Vocabulary>,
    shapes: Vec<ShapeRecordV7>,
    skipped: Vec<Skipped>,
    idf: Vec<f32>,
}

impl From<IndexV7> for Index {
    fn from(i: IndexV7) -> Index {
        let p = i.params;
        Index {
            params: IndexParams {
                descriptor: p.descriptor,
                vocab_size: p.vocab_size,
                sample_cap: p.sample_cap,
                seed: p.seed,
                distance: p.distance,
                scale_range: p.scale_range,
                part_matching: p.part_matching,
                standardise: p.standardise,
                views: ViewParams::NONE,
            },
            vocabulary: i.vocabulary,
            local_vocabulary: i.local_vocabulary,
            shapes: i
                .shapes
                .into_iter()
                .map(|s| ShapeRecord {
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
                    views: Vec::new(),
                    open_boundary: 0.0,
                })
                .collect(),
            skipped: i.skipped,
            idf: i.idf,
        }
    }
}

/// The bytes a build of format `version` (6 or 7) would have written for `index` (its
/// views and boundaries dropped): for tests of reading old files.
#[doc(hidden)]
pub fn encode_before_views(index: &Index, version: u32) -> Result<Vec<u8>, String> {
    let p = &index.params;
    let old = IndexV7 {
        params: IndexParamsV7 {
            descriptor: p.descriptor.clone(),
            vocab_size: p.vocab_size,
            sample_cap: p.sample_cap,
            seed: p.seed,
            distance: p.distance,
            scale_range: p.scale_range,
            part_matching: p.part_matching,
            standardise: p.standardise,
        },
        vocabulary: index.vocabulary.clone(),
        local_vocabulary: index.local_vocabulary.clone(),
        shapes: index
            .shapes
            .iter()
            .map(|s| ShapeRecordV7 {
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
            })
            .collect(),
        skipped: index.skipped.clone(),
        idf: index.idf.clone(),
    };
    let kind = crate::format::Kind {
        version,
        ..INDEX_FORMAT
    };
    crate::format::encode(&kind, &old)
}
