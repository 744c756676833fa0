//! The on-disk descriptor cache: one file per (mesh content, descriptor parameters), so a
//! re-index or an `add` skips the eigensolve of every mesh it has seen.
//!
//! Safe for concurrent writers (threads, processes, hosts sharing a folder): each entry is
//! written whole to a temporary file no other writer uses and renamed into place
//! ([`format::write_atomic`]), so a reader sees no file, or one complete entry; two writers
//! of one entry compute the same bytes and the last rename wins. A damaged entry (checksum)
//! reads as a miss and is recomputed.

use std::path::{Path, PathBuf};

use heatseek_index::{format, Described, IndexParams};
use serde::{Deserialize, Serialize};

/// The descriptor cache's container kind. Version 2: entries record the power-of-two
/// rescale (`Described::rescaled_by`); version 3: and the refinement
/// (`Described::refinement`) and the local signature (`Described::local`); version 4: the
/// partial views (`Described::views`); version 5: described without spikes
/// (`heatseek_descriptor::spectrum::despiked`; a version-4 entry of a mesh with spikes
/// holds its spikes' descriptors); version 6: the plane views (`Described::plane_views`).
/// Older entries are recomputed.
const CACHE_FORMAT: format::Kind = format::Kind {
    magic: *b"HSXDESC\0",
    version: 6,
    oldest: 6,
    what: "heatseek descriptor cache entry",
};

/// The entries' format version (what a fuzz target must wrap a body in to reach the
/// decoder).
pub const CACHE_VERSION: u32 = CACHE_FORMAT.version;

/// Cache entry: descriptors of one file for one parameter set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct CacheEntry {
    pub(crate) described: Described,
    pub(crate) vertices: u32,
    pub(crate) faces: u32,
}

/// Where the entry of a file with content hash `hash` lives for these parameters.
pub(crate) fn cache_path(dir: &Path, hash: &[u8; 32], params: &IndexParams) -> PathBuf {
    let mut h = blake3::Hasher::new();
    h.update(b"heatseek descriptor cache v1\0");
    h.update(hash);
    let p = bincode::serde::encode_to_vec(&params.descriptor, bincode::config::standard())
        .unwrap_or_default();
    h.update(&p);
    // The views are part of the entry (`Described::views`, `Described::plane_views`).
    let v = bincode::serde::encode_to_vec(params.views, bincode::config::standard())
        .unwrap_or_default();
    h.update(&v);
    // And the rules that pick the mesh described (spikes, fairing): a mesh with spikes is
    // described anew when they change.
    h.update(&heatseek_descriptor::spectrum::surface_rules());
    dir.join(format!("{}.hsd", h.finalize().to_hex()))
}

fn load(path: &Path) -> Result<CacheEntry, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    decode(&bytes).map_err(|e| format!("{}: {e}", path.display()))
}

fn decode(bytes: &[u8]) -> Result<CacheEntry, String> {
    format::decode::<CacheEntry>(&CACHE_FORMAT, bytes)
        .map(|(e, _)| e)
        .map_err(|e| e.to_string())
}

/// The cached descriptors of a file whose bytes hash (blake3) to `content_hash`, for an
/// index with `params`, from the cache folder `dir`; `None` when there is no such entry
/// or it is damaged. For the query side: a query file that ingest has described (same
/// content, same parameters) needs no eigensolve, and gets its stored bag bit for bit.
pub fn cached_descriptors(
    dir: &Path,
    content_hash: &[u8; 32],
    params: &IndexParams,
) -> Option<Described> {
    read_cache(&cache_path(dir, content_hash, params)).map(|e| e.described)
}

/// The entry at `path`; `None` when absent or damaged (either way: recompute).
pub(crate) fn read_cache(path: &Path) -> Option<CacheEntry> {
    load(path).ok()
}

/// Writes one entry atomically. A failed write only costs a recomputation next time.
pub(crate) fn write_cache(path: &Path, e: &CacheEntry) {
    if let Ok(bytes) = format::encode(&CACHE_FORMAT, e) {
        let _ = format::write_atomic(path, &bytes, format::Fault::default());
    }
}

/// Whether `path` is one complete, valid cache entry (what the concurrency tests check;
/// also usable by a tool that audits a shared cache folder).
pub fn check(path: &Path) -> Result<(), String> {
    load(path).map(|_| ())
}

/// The descriptors stored in an entry's bytes, checked as [`check`] checks a file (what
/// the `descriptor_cache` fuzz target feeds; ingest turns them into bags).
pub fn described_from_bytes(bytes: &[u8]) -> Result<Described, String> {
    decode(bytes).map(|e| e.described)
}

#[cfg(test)]
mod tests {
    use super::*;
    use heatseek_descriptor::Descriptors;
    use heatseek_index::BagTimings;
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

    /// An entry whose every number is derived from `tag`, so a mixed file is recognisable.
    fn entry(tag: u32, n: usize) -> CacheEntry {
        let dim = 6;
        CacheEntry {
            described: Described {
                descriptors: Descriptors {
                    dim,
                    values: vec![tag as f32; n * dim],
                    vertex_area: vec![tag as f64; n],
                    component: vec![tag; n],
                    valid: vec![true; n],
                },
                band: (tag as f64, tag as f64),
                rescaled_by: 0,
                components: tag,
                local: None,
                views: Vec::new(),
                plane_views: Vec::new(),
                refinement: Default::default(),
                timings: BagTimings::default(),
                open_boundary: 0.0,
            },
            vertices: tag,
            faces: tag,
        }
    }

    #[test]
    fn concurrent_writers_of_one_entry_never_leave_a_torn_or_mixed_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("entry.hsd");
        let n = 40_000; // ~1.3 MB per entry: writes take long enough to overlap.
        let done = AtomicBool::new(false);
        let seen = AtomicUsize::new(0);
        std::thread::scope(|s| {
            let writers: Vec<_> = (0..4u32)
                .map(|w| {
                    let path = &path;
                    s.spawn(move || {
                        for i in 0..15u32 {
                            write_cache(path, &entry(1 + w * 100 + i, n));
                        }
                    })
                })
                .collect();
            for _ in 0..2 {
                s.spawn(|| {
                    while !done.load(Ordering::SeqCst) {
                        match std::fs::read(&path) {
                            Err(e) => assert_eq!(e.kind(), std::io::ErrorKind::NotFound),
                            Ok(bytes) => {
                                let e = format::decode::<CacheEntry>(&CACHE_FORMAT, &bytes)
                                    .expect("a reader saw a torn entry")
                                    .0;
                                assert_eq!(e, entry(e.vertices, n), "a mixed entry");
                                seen.fetch_add(1, Ordering::SeqCst);
                            }
                        }
                    }
                });
            }
            for w in writers {
                w.join().unwrap();
            }
            done.store(true, Ordering::SeqCst);
        });
        assert!(
            seen.load(Ordering::SeqCst) > 0,
            "readers never saw an entry"
        );
        let last = read_cache(&path).expect("final entry");
        assert_eq!(last, entry(last.vertices, n));
        let names: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["entry.hsd"], "temporary files left behind");
    }

    #[test]
    fn check_refuses_a_damaged_entry() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("e.hsd");
        write_cache(&path, &entry(7, 10));
        check(&path).unwrap();
        let mut b = std::fs::read(&path).unwrap();
        let k = b.len() - 3;
        b[k] ^= 0xff;
        std::fs::write(&path, &b).unwrap();
        let err = check(&path).unwrap_err();
        assert!(err.contains("e.hsd") && err.contains("checksum"), "{err}");
        assert!(read_cache(&path).is_none());
    }
}
