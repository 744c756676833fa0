//! The evaluation's eigenpair cache: protocol 2 eigensolves thousands of variants, and a
//! change of the bag, the matching or the distance does not change one of them. With a
//! cache folder (`heatseek eval --cache DIR`) every variant's [`ShapeSpectrum`] is kept on
//! disk, keyed by what made it — the source file's content hash, the variant's kind,
//! strength and seed, [`generator_version`] and the spectrum parameters — so a rerun skips
//! both the variant's generation and its eigensolve.
//!
//! Entries use the index crate's container (magic, version, checksum); a corrupt,
//! truncated or unreadable entry is a miss and is recomputed, never an error. Writes are
//! atomic (temporary file + rename), so concurrent runs never see a torn entry.

use std::path::{Path, PathBuf};

use heatseek_descriptor::{ShapeSpectrum, SpectrumParams};
use heatseek_index::format;

/// The version of a variant kind's generator: bump a kind's number whenever its output
/// changes for the same inputs (a new strength table, a fixed bug), so its cached spectra
/// are recomputed and every other kind's are kept. `scale` and `scale-down` are 2: their
/// strengths reach 1e-6..1e6 since issue 20.
pub fn generator_version(kind: &str) -> u32 {
    match kind {
        "scale" | "scale-down" => 2,
        _ => 1,
    }
}

/// Whether `mesh` has spikes, which its spectrum is computed without
/// (`heatseek_descriptor::spectrum::despiked`).
fn has_spikes(mesh: &heatseek_mesh::TriMesh) -> bool {
    !heatseek_mesh::spikes::find(mesh).is_empty()
}

/// `key`, or for a mesh with spikes a key that also names the spike rule
/// ([`heatseek_mesh::spikes::SPIKE_RATIO`], [`heatseek_mesh::spikes::MIN_HEIGHT`]): the
/// spectra of meshes without spikes keep the keys they had before the rule.
fn with_spikes(key: String, spiky: bool) -> String {
    if !spiky {
        return key;
    }
    let mut h = blake3::Hasher::new();
    h.update(b"heatseek eval despiked\0");
    h.update(&heatseek_mesh::spikes::SPIKE_RATIO.to_le_bytes());
    h.update(&heatseek_mesh::spikes::MIN_HEIGHT.to_le_bytes());
    h.update(key.as_bytes());
    h.finalize().to_hex().to_string()
}

const SPECTRUM_FORMAT: format::Kind = format::Kind {
    magic: *b"HSXEVSPC",
    version: 1,
    oldest: 1,
    what: "heatseek eval spectrum cache entry",
};

/// A folder of cached spectra, or nothing (every lookup computes).
#[derive(Clone, Debug, Default)]
pub struct SpectraCache {
    dir: Option<PathBuf>,
}

impl SpectraCache {
    /// Spectra under `dir/eval-spectra` (created on first write); `None`: no cache.
    pub fn new(dir: Option<&Path>) -> SpectraCache {
        SpectraCache {
            dir: dir.map(|d| d.join("eval-spectra")),
        }
    }

    /// The key of a variant's spectrum: source content (hex hash), kind, strength, seed.
    pub fn variant_key(
        source_hash: &str,
        kind: &str,
        strength: u8,
        seed: u64,
        params: &SpectrumParams,
    ) -> String {
        let mut h = variant_hasher(
            b"heatseek eval variant spectrum\0",
            source_hash,
            kind,
            strength,
            seed,
        );
        h.update(params_bytes(params).as_slice());
        h.finalize().to_hex().to_string()
    }

    /// The key of a collection shape's spectrum: its content hash and the parameters
    /// (and, for a mesh with spikes, [`with_spikes`]).
    pub fn shape_key(
        source_hash: &str,
        params: &SpectrumParams,
        shape: heatseek_mesh::ShapeRef<'_>,
    ) -> String {
        let mut h = blake3::Hasher::new();
        h.update(b"heatseek eval shape spectrum\0");
        h.update(source_hash.as_bytes());
        h.update(b"\0");
        h.update(params_bytes(params).as_slice());
        let key = h.finalize().to_hex().to_string();
        let spiky = match shape {
            heatseek_mesh::ShapeRef::Mesh(m) => has_spikes(m),
            heatseek_mesh::ShapeRef::Cloud(_) => false,
        };
        with_spikes(key, spiky)
    }

    /// The spectrum of one variant through the cache: `make` builds the (clean) variant,
    /// `describe` solves it under the parameters it is given. Whether the variant is faired
    /// (with `fairing_only_noisy`) and whether it has spikes depend on the variant, so on
    /// the first run it is made first (cheap next to an eigensolve) and keyed by the
    /// parameters resolved for it (`SpectrumParams::for_shape`) and [`with_spikes`]; both
    /// decisions are cached. The bool says whether the spectrum came from the cache.
    #[allow(clippy::too_many_arguments)]
    pub fn variant_spectrum(
        &self,
        source_hash: &str,
        kind: &str,
        strength: u8,
        seed: u64,
        params: &SpectrumParams,
        make: impl FnOnce() -> Result<heatseek_mesh::TriMesh, String>,
        describe: impl FnOnce(&heatseek_mesh::TriMesh, &SpectrumParams) -> Result<ShapeSpectrum, String>,
    ) -> Result<(ShapeSpectrum, bool), String> {
        // The decision (and whether the variant has spikes, which the spectrum removes
        // first: `heatseek_descriptor::spectrum::despiked`) is cached too, so a rerun whose
        // spectra are all cached makes no variant at all (it was most of a cached
        // evaluation's time).
        let dkey = Self::decision_key(&Self::variant_key(
            source_hash,
            kind,
            strength,
            seed,
            params,
        ));
        if let Some((noisy, spiky)) = self.decision(&dkey) {
            let p = params.resolved(noisy);
            let key = with_spikes(
                Self::variant_key(source_hash, kind, strength, seed, &p),
                spiky,
            );
            return self.get_or_compute(&key, || describe(&make()?, &p));
        }
        let m = make()?;
        let p = params.for_shape(&m);
        let spiky = has_spikes(&m);
        self.store_decision(&dkey, p.fairing != 0.0, spiky);
        let key = with_spikes(
            Self::variant_key(source_hash, kind, strength, seed, &p),
            spiky,
        );
        self.get_or_compute(&key, || describe(&m, &p))
    }

    /// The key of the only-noisy rule's decision for a variant, from `unresolved`, the
    /// key of its spectrum under the parameters before the rule is resolved, and the
    /// rules (`heatseek_descriptor::spectrum::surface_rules`).
    fn decision_key(unresolved: &str) -> String {
        let mut h = blake3::Hasher::new();
        h.update(b"heatseek eval fairing and spikes decision\0");
        h.update(&heatseek_descriptor::spectrum::surface_rules());
        h.update(unresolved.as_bytes());
        h.finalize().to_hex().to_string()
    }

    /// A cached decision (whether the variant looks noisy, whether it has spikes); None
    /// on a miss or without a cache. Two bytes, `1` or `0` each; anything else is a miss.
    fn decision(&self, key: &str) -> Option<(bool, bool)> {
        let dir = self.dir.as_ref()?;
        let bytes = std::fs::read(dir.join(format!("{key}.fair"))).ok()?;
        let flag = |b: u8| match b {
            b'1' => Some(true),
            b'0' => Some(false),
            _ => None,
        };
        match bytes.as_slice() {
            [a, b] => Some((flag(*a)?, flag(*b)?)),
            _ => None,
        }
    }

    /// A variant's longest boundary loop over √area (whether a query meets the library's
    /// partial views, `heatseek_index::is_open`) through the cache, so a rerun whose
    /// spectra are cached makes no variant: the cached value (a `.open` file beside the
    /// spectra, keyed like a spectrum without the parameters, which do not change the
    /// mesh), else `make()`'s mesh's, stored. Returns the value and the mesh when it was
    /// made (for the caller to describe instead of making it again).
    pub fn variant_boundary(
        &self,
        source_hash: &str,
        kind: &str,
        strength: u8,
        seed: u64,
        make: impl FnOnce() -> Result<heatseek_mesh::TriMesh, String>,
    ) -> Result<(f32, Option<heatseek_mesh::TriMesh>), String> {
        let h = variant_hasher(
            // The rule's version: loops of a few edges stopped counting
            // (`heatseek_mesh::crop::DEFECT_LOOP_EDGES`).
            b"heatseek eval variant boundary, defect loops left out\0",
            source_hash,
            kind,
            strength,
            seed,
        );
        let key = h.finalize().to_hex().to_string();
        let path = self.dir.as_ref().map(|d| d.join(format!("{key}.open")));
        if let Some(b) = path
            .as_ref()
            .and_then(|p| std::fs::read_to_string(p).ok())
            .and_then(|t| t.trim().parse::<f32>().ok())
            .filter(|b| b.is_finite() && *b >= 0.0)
        {
            return Ok((b, None));
        }
        let m = make()?;
        let b = heatseek_mesh::crop::longest_boundary_loop(&m) as f32;
        if let (Some(dir), Some(p)) = (&self.dir, &path) {
            // A failed write only costs making the variant again next time.
            if std::fs::create_dir_all(dir).is_ok() {
                let _ = format::write_atomic(p, b.to_string().as_bytes(), format::Fault::default());
            }
        }
        Ok((b, Some(m)))
    }

    fn store_decision(&self, key: &str, noisy: bool, spiky: bool) {
        let Some(dir) = &self.dir else { return };
        // A failed write only costs making the variant again next time.
        if std::fs::create_dir_all(dir).is_ok() {
            let flag = |b: bool| if b { b'1' } else { b'0' };
            let path = dir.join(format!("{key}.fair"));
            let _ =
                format::write_atomic(&path, &[flag(noisy), flag(spiky)], format::Fault::default());
        }
    }

    /// The cached spectrum for `key`, or `compute()`'s (stored when it succeeds). The
    /// bool says whether it came from the cache.
    pub fn get_or_compute<E>(
        &self,
        key: &str,
        compute: impl FnOnce() -> Result<ShapeSpectrum, E>,
    ) -> Result<(ShapeSpectrum, bool), E> {
        let Some(dir) = &self.dir else {
            return compute().map(|s| (s, false));
        };
        let path = dir.join(format!("{key}.hss"));
        if let Some(s) = std::fs::read(&path)
            .ok()
            .and_then(|b| format::decode::<ShapeSpectrum>(&SPECTRUM_FORMAT, &b).ok())
            .map(|(s, _)| s)
        {
            return Ok((s, true));
        }
        let s = compute()?;
        // A failed write only costs a recomputation next time.
        if std::fs::create_dir_all(dir).is_ok() {
            if let Ok(bytes) = format::encode(&SPECTRUM_FORMAT, &s) {
                let _ = format::write_atomic(&path, &bytes, format::Fault::default());
            }
        }
        Ok((s, false))
    }
}

/// A hasher fed with what identifies a variant's mesh (after `tag`, the entry's kind):
/// the kind's generator version, the source's content, the kind, strength and seed.
fn variant_hasher(
    tag: &[u8],
    source_hash: &str,
    kind: &str,
    strength: u8,
    seed: u64,
) -> blake3::Hasher {
    let mut h = blake3::Hasher::new();
    h.update(tag);
    h.update(&generator_version(kind).to_le_bytes());
    h.update(source_hash.as_bytes());
    h.update(b"\0");
    h.update(kind.as_bytes());
    h.update(b"\0");
    h.update(&[strength]);
    h.update(&seed.to_le_bytes());
    h
}

/// The parameters as they enter a key. Without fairing the key is what it was before
/// `SpectrumParams::fairing` existed, so spectra cached then stay valid (with fairing it
/// names `VERY_NOISY_BALANCE`, since spectra faired once were cached); likewise without
/// `fairing_only_noisy`, which callers resolve per shape first (`SpectrumParams::for_shape`),
/// so a faired noisy variant shares its entry with an explicit `--fairing` run.
fn params_bytes(p: &SpectrumParams) -> Vec<u8> {
    let mut v = serde_json::to_value(p).unwrap_or_default();
    if let Some(o) = v.as_object_mut() {
        if p.fairing == 0.0 {
            o.remove("fairing");
        } else {
            // A faired mesh's spectrum also depends on when it gets a second step.
            o.insert(
                "very_noisy_balance".into(),
                heatseek_descriptor::spectrum::VERY_NOISY_BALANCE.into(),
            );
        }
        if !p.fairing_only_noisy {
            o.remove("fairing_only_noisy");
        }
    }
    serde_json::to_vec(&v).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use heatseek_descriptor::spectrum;
    use heatseek_mesh::subdivide::icosphere;
    use heatseek_mesh::TriMesh;

    #[test]
    fn second_lookup_is_a_hit_with_the_same_spectrum() {
        let dir = tempfile::tempdir().unwrap();
        let cache = SpectraCache::new(Some(dir.path()));
        let p = SpectrumParams {
            k: 10,
            ..Default::default()
        };
        let m = icosphere(2);
        let key = SpectraCache::variant_key("abc", "noise", 3, 7, &p);
        assert_ne!(key, SpectraCache::variant_key("abc", "noise", 4, 7, &p));
        assert_ne!(key, SpectraCache::shape_key("abc", &p, (&m).into()));
        let faired = SpectrumParams {
            fairing: 1e-4,
            ..p.clone()
        };
        assert_ne!(
            key,
            SpectraCache::variant_key("abc", "noise", 3, 7, &faired)
        );
        // Keys without fairing are those of caches written before the field existed.
        assert!(!String::from_utf8(params_bytes(&p))
            .unwrap()
            .contains("fairing"));
        assert!(String::from_utf8(params_bytes(&faired))
            .unwrap()
            .contains("fairing"));
        let (a, hit) = cache.get_or_compute(&key, || spectrum(&m, &p)).unwrap();
        assert!(!hit);
        let (b, hit) = cache
            .get_or_compute(&key, || -> Result<ShapeSpectrum, String> {
                Err("must not be called".into())
            })
            .unwrap();
        assert!(hit);
        assert_eq!(a, b);
        // A corrupt entry is a miss, recomputed.
        let f = dir.path().join("eval-spectra").join(format!("{key}.hss"));
        std::fs::write(&f, b"garbage").unwrap();
        let (c, hit) = cache.get_or_compute(&key, || spectrum(&m, &p)).unwrap();
        assert!(!hit);
        assert_eq!(a, c);
    }

    /// The index's fairing rule, at a small k.
    fn only_noisy() -> SpectrumParams {
        SpectrumParams {
            k: 10,
            fairing: 1e-4,
            fairing_only_noisy: true,
            ..Default::default()
        }
    }

    /// `mesh`'s spectrum as variant (`kind`, `strength`) of source "abc": computed on the
    /// first lookup, and found on the second without making the variant.
    fn made_once(
        cache: &SpectraCache,
        kind: &str,
        strength: u8,
        p: &SpectrumParams,
        mesh: TriMesh,
    ) -> ShapeSpectrum {
        let describe = |m: &TriMesh, q: &SpectrumParams| spectrum(m, q).map_err(|e| e.to_string());
        let (a, hit) = cache
            .variant_spectrum("abc", kind, strength, 7, p, || Ok(mesh), describe)
            .unwrap();
        assert!(!hit);
        let (b, hit) = cache
            .variant_spectrum(
                "abc",
                kind,
                strength,
                7,
                p,
                || Err("must not be made".into()),
                describe,
            )
            .unwrap();
        assert!(hit);
        assert_eq!(a, b);
        a
    }

    #[test]
    fn a_cached_only_noisy_variant_is_not_made_again() {
        let dir = tempfile::tempdir().unwrap();
        let cache = SpectraCache::new(Some(dir.path()));
        let p = only_noisy();
        let a = made_once(&cache, "noise", 1, &p, icosphere(2));
        // The clean sphere was not faired: its entry is the no-fairing one.
        let plain = p.resolved(false);
        let (c, hit) = cache
            .get_or_compute(
                &SpectraCache::variant_key("abc", "noise", 1, 7, &plain),
                || -> Result<ShapeSpectrum, String> { Err("must be cached".into()) },
            )
            .unwrap();
        assert!(hit);
        assert_eq!(a, c);
    }

    #[test]
    fn a_variant_with_spikes_has_its_own_entry_and_is_not_made_again() {
        let dir = tempfile::tempdir().unwrap();
        let cache = SpectraCache::new(Some(dir.path()));
        let p = only_noisy();
        let mut spiky = icosphere(2);
        spiky.positions[7] = spiky.positions[7].map(|x| 4.0 * x);
        assert!(has_spikes(&spiky));
        made_once(&cache, "shot-noise", 5, &p, spiky.clone());
        // Not under the key a clean variant would have: a spectrum cached before the spike
        // rule (with the spikes in it) is not used.
        let resolved = p.for_shape(&spiky);
        let clean_key = SpectraCache::variant_key("abc", "shot-noise", 5, 7, &resolved);
        let missed = cache.get_or_compute(&clean_key, || -> Result<ShapeSpectrum, String> {
            Err("not cached".into())
        });
        assert!(missed.is_err());
        assert_eq!(
            with_spikes(clean_key.clone(), false),
            clean_key,
            "clean variants keep their keys"
        );
        assert_ne!(
            SpectraCache::shape_key("abc", &p, (&spiky).into()),
            SpectraCache::shape_key("abc", &p, (&icosphere(2)).into())
        );
    }
}
