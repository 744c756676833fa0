//! Memory: an index file of N bytes never makes `Index::from_bytes` allocate much more than
//! a small multiple of N, even when its body (with a correct checksum, as a forged or
//! buggy writer would make it) carries length prefixes of 2^31 or 2^62 anywhere. A counting
//! global allocator measures the peak of live heap bytes during each read.

use std::path::Path;

use heatseek_index::{Index, IndexParams, PartBag, ShapeRecord, Skipped, Vocabulary};

/// Peak live bytes allowed per input byte, plus a constant. The decoder may claim up to 8
/// bytes per body byte, rounded up to a power of four (so up to 32 per byte), at least
/// 64 KiB; serde preallocates at most 1 MiB for a sequence whatever its claimed length.
const FACTOR: usize = 32;
const SLACK: usize = (1 << 20) + (128 << 10);

#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::peak_of;

fn small_index() -> Index {
    let dim = 6;
    let v = 4;
    let samples: Vec<f32> = (0..40 * dim).map(|i| ((i * 7) % 11) as f32).collect();
    let vocabulary = Vocabulary::train(&samples, dim, &[1.0; 40], v, 1).unwrap();
    let bag = |k: usize| {
        let mut b = vec![0.0f32; v];
        b[k % v] = 1.0;
        b
    };
    let shapes = (0..3)
        .map(|i| ShapeRecord {
            id: i,
            path: format!("class{i}/shape{i}.ply"),
            class: format!("class{i}"),
            vertices: 100,
            faces: 196,
            components: 2,
            bag: bag(i as usize),
            parts: vec![PartBag {
                area_fraction: 0.5,
                bag: bag(i as usize + 1),
            }],
            local: None,
            band: (-3.0, 4.0),
            fits_window: true,
            content_hash: "ab".repeat(32),
            views: Vec::new(),
            plane_views: Vec::new(),
            open_boundary: 0.0,
        })
        .collect();
    Index {
        params: IndexParams {
            vocab_size: v,
            ..IndexParams::default()
        },
        vocabulary,
        local_vocabulary: None,
        shapes,
        skipped: vec![Skipped {
            path: "bad.obj".into(),
            reason: "no faces".into(),
        }],
        idf: vec![1.0; v],
    }
}

/// The container around `body` with a correct length and checksum.
fn wrap(file: &[u8], body: &[u8]) -> Vec<u8> {
    let version = u32::from_le_bytes(file[8..12].try_into().unwrap());
    let mut h = crc32fast::Hasher::new();
    h.update(&version.to_le_bytes());
    h.update(&(body.len() as u64).to_le_bytes());
    h.update(body);
    let mut out = file[..12].to_vec();
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(&h.finalize().to_le_bytes());
    out.extend_from_slice(body);
    out
}

#[test]
fn hostile_length_prefixes_do_not_allocate_them() {
    let index = small_index();
    let file = index.to_bytes().unwrap();
    let body = &file[24..];
    // The valid file opens (so the mutations below start from a real body).
    assert_eq!(Index::from_bytes(&file, Path::new("x.hsx")).unwrap(), index);
    // bincode varints: 0xFC + u32 (2^31), 0xFD + u64 (2^62).
    let claims: [&[u8]; 2] = [&[0xFC, 0, 0, 0, 0x80], &[0xFD, 0, 0, 0, 0, 0, 0, 0, 0x40]];
    let mut tried = 0;
    let mut failures = Vec::new();
    let mut worst = 0usize;
    for claim in claims {
        for at in 0..body.len() {
            for insert in [false, true] {
                let mut b = body.to_vec();
                if insert {
                    b.splice(at..at, claim.iter().copied());
                } else {
                    let end = (at + claim.len()).min(b.len());
                    b.splice(at..end, claim.iter().copied());
                }
                let data = wrap(&file, &b);
                let peak = peak_of(|| {
                    let _ = Index::from_bytes(&data, Path::new("x.hsx"));
                });
                tried += 1;
                worst = worst.max(peak);
                if peak > FACTOR * data.len() + SLACK {
                    failures.push(format!(
                        "claim {claim:x?} {} at {at}: peak {peak} bytes for {} bytes",
                        if insert { "inserted" } else { "written" },
                        data.len()
                    ));
                }
            }
        }
    }
    assert!(tried > 1000, "{tried}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    eprintln!(
        "{tried} hostile bodies of ~{} bytes: largest peak {worst} bytes",
        body.len()
    );
}
