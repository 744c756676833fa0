//! Synthetic shape families: the project's own labelled data, with known classes, poses
//! and topology.
//!
//! Each class ([`classes::CLASSES`]) is a skeleton of capsules (plus a few rounded boxes)
//! posed by joint angles drawn from a seeded ChaCha stream, blended into one smooth
//! signed distance field (polynomial smooth-min, [`sdf`]), sampled on a regular grid and
//! meshed with fast-surface-nets ([`mesher`]). Every mesh is then checked ([`check`]):
//! closed, manifold, consistently oriented, with the class's intended number of
//! components and genus; a pose that fails (two limbs touching would add a handle;
//! surface nets can make a non-manifold edge where two sheets pass through one cell) is
//! re-drawn from the same stream, so results stay deterministic.
//!
//! Sizes: the grid cell is `class.size / resolution`, the same for every pose of a class;
//! `resolution` 40 gives about 2–4k vertices, 100 about 12–25k. Or ask for
//! [`SynthOptions::target_vertices`] and the resolution is fitted per shape.
//!
//! ```
//! use heatseek_eval::synth::{generate, SynthOptions};
//! let shapes = generate(&SynthOptions {
//!     classes: vec!["dumbbell".into()],
//!     poses: 2,
//!     resolution: 24,
//!     ..Default::default()
//! })
//! .unwrap();
//! assert_eq!(shapes.len(), 2);
//! assert!(heatseek_eval::synth::check::check(&shapes[0].mesh).is_closed_manifold());
//! ```

pub mod check;
pub mod classes;
pub mod io;
pub mod mesher;
pub mod sdf;

use std::path::{Path, PathBuf};

use heatseek_mesh::TriMesh;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use classes::{class, ClassDef, CLASSES};
pub use io::MeshFormat;

/// What to generate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SynthOptions {
    /// Class names (see [`class_names`]); empty means all classes.
    pub classes: Vec<String>,
    /// Poses per class.
    pub poses: usize,
    /// Seed of every pose stream.
    pub seed: u64,
    /// Grid cells across the class's nominal size (vertex count grows with its square).
    pub resolution: usize,
    /// When set, the resolution is fitted per shape to land near this many vertices.
    pub target_vertices: Option<usize>,
    /// Poses drawn per shape before giving up on finding a valid one.
    pub max_attempts: usize,
}

impl Default for SynthOptions {
    fn default() -> Self {
        Self {
            classes: Vec::new(),
            poses: 10,
            seed: 0,
            resolution: 48,
            target_vertices: None,
            max_attempts: 24,
        }
    }
}

/// One generated shape.
#[derive(Clone, Debug, PartialEq)]
pub struct SynthShape {
    /// Class name.
    pub class: String,
    /// Pose index within the class.
    pub pose: usize,
    /// The pose vector that was meshed (entries in [-1, 1]); re-posing starts from it.
    pub params: Vec<f64>,
    /// Grid resolution used.
    pub resolution: usize,
    /// The closed manifold mesh.
    pub mesh: TriMesh,
}

/// Why generation failed.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// A class name that does not exist.
    #[error("unknown shape class {0:?} (known: {known})", known = class_names().join(", "))]
    UnknownClass(String),
    /// No valid mesh within the allowed attempts.
    #[error("class {class} pose {pose}: no valid mesh in {attempts} attempts (last: {reason})")]
    Invalid {
        /// Class.
        class: String,
        /// Pose index.
        pose: usize,
        /// Attempts made.
        attempts: usize,
        /// What the last check found.
        reason: String,
    },
    /// A resolution too small to mesh anything, or over [`MAX_RESOLUTION`].
    #[error("resolution {0} is outside 8..={MAX_RESOLUTION}")]
    Resolution(usize),
    /// More poses or vertices than the generator makes ([`MAX_POSES`], [`MAX_VERTICES`]).
    #[error("{what} {asked} is over the generator's {most}")]
    TooMany {
        /// "poses per class" or "vertices per shape".
        what: &'static str,
        /// What was asked for.
        asked: usize,
        /// The most it makes.
        most: usize,
    },
    /// Writing failed.
    #[error("writing {path}: {source}")]
    Io {
        /// File or folder.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
}

/// Names of all classes, in order.
pub fn class_names() -> Vec<&'static str> {
    CLASSES.iter().map(|c| c.name).collect()
}

fn resolve_classes(names: &[String]) -> Result<Vec<&'static ClassDef>, SynthError> {
    if names.is_empty() {
        return Ok(CLASSES.iter().collect());
    }
    names
        .iter()
        .map(|n| class(n).ok_or_else(|| SynthError::UnknownClass(n.clone())))
        .collect()
}

/// FNV-1a of a name: a hash that never changes between Rust versions.
fn fnv(s: &str) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for b in s.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// SplitMix64 finaliser: decorrelates nearby seeds.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The random stream of one (seed, class, pose, purpose): independent of which other
/// classes or poses are generated.
pub fn stream(seed: u64, class: &str, pose: u64, purpose: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(mix(mix(mix(seed) ^ fnv(class)) ^ pose) ^ purpose)
}

/// Pose entries are multiples of 1/4096: their decimal text in `synth.json` has at most
/// 12 digits after the point, which reads back bit-exactly, so a manifest row re-meshes to
/// exactly the same shape.
fn quantise(u: f64) -> f64 {
    (u.clamp(-1.0, 1.0) * 4096.0).round() / 4096.0
}

fn draw(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    (0..n)
        .map(|_| quantise(rng.random::<f64>() * 2.0 - 1.0))
        .collect()
}

/// Meshes class `c` at pose vector `u` with `resolution` cells across its nominal size
/// (no validation).
pub fn mesh_pose(c: &ClassDef, u: &[f64], resolution: usize) -> TriMesh {
    let solid = (c.build)(u);
    io::as_stored(&mesher::mesh_solid(&solid, c.size / resolution as f64))
}

/// Checks a mesh of class `c`: closed, manifold, oriented, intended components and genus.
pub fn validate(c: &ClassDef, mesh: &TriMesh) -> Result<(), String> {
    let t = check::check(mesh);
    if !t.is_closed_manifold() {
        return Err(format!("not a closed manifold: {t:?}"));
    }
    if t.components != c.components {
        return Err(format!(
            "{} components, want {}",
            t.components, c.components
        ));
    }
    if t.genus != c.genus {
        return Err(format!("genus {}, want {}", t.genus, c.genus));
    }
    Ok(())
}

/// Meshes `u`, fitting the resolution to `target` vertices when given (one correction:
/// vertex count grows with the square of the resolution).
fn mesh_fitted(
    c: &ClassDef,
    u: &[f64],
    resolution: usize,
    target: Option<usize>,
) -> (TriMesh, usize) {
    let mesh = mesh_pose(c, u, resolution);
    let Some(target) = target else {
        return (mesh, resolution);
    };
    let n = mesh.vertex_count().max(1) as f64;
    let r = ((resolution as f64 * (target as f64 / n).sqrt()).round() as usize).max(8);
    if r == resolution {
        (mesh, r)
    } else {
        (mesh_pose(c, u, r), r)
    }
}

/// Finds a valid mesh from the pose vectors `candidate(attempt)`.
fn first_valid(
    c: &ClassDef,
    pose: usize,
    opts: &SynthOptions,
    mut candidate: impl FnMut(usize) -> Vec<f64>,
) -> Result<SynthShape, SynthError> {
    if !(8..=MAX_RESOLUTION).contains(&opts.resolution) {
        return Err(SynthError::Resolution(opts.resolution));
    }
    if let Some(v) = opts.target_vertices.filter(|&v| v > MAX_VERTICES) {
        return Err(SynthError::TooMany {
            what: "vertices per shape",
            asked: v,
            most: MAX_VERTICES,
        });
    }
    let mut reason = String::new();
    let attempts = opts.max_attempts.max(1);
    for attempt in 0..attempts {
        let u = candidate(attempt);
        let (mesh, resolution) = mesh_fitted(c, &u, opts.resolution, opts.target_vertices);
        match validate(c, &mesh) {
            Ok(()) => {
                return Ok(SynthShape {
                    class: c.name.to_string(),
                    pose,
                    params: u,
                    resolution,
                    mesh,
                })
            }
            Err(e) => reason = e,
        }
    }
    Err(SynthError::Invalid {
        class: c.name.to_string(),
        pose,
        attempts,
        reason,
    })
}

/// Generates pose `pose` of class `c`.
pub fn generate_one(
    c: &ClassDef,
    pose: usize,
    opts: &SynthOptions,
) -> Result<SynthShape, SynthError> {
    let mut rng = stream(opts.seed, c.name, pose as u64, 0);
    first_valid(c, pose, opts, |_| draw(&mut rng, c.params))
}

/// Re-poses `shape` (isometric articulation, as far as capsule joints are isometric):
/// the pose vector moves from the shape's own towards a fresh random pose by
/// `strength / 5` of the way (strength 5 = an unrelated pose of the same class), at the
/// shape's resolution. Deterministic in (`shape`, `strength`, `seed`).
pub fn repose(
    shape: &SynthShape,
    strength: u8,
    seed: u64,
    max_attempts: usize,
) -> Result<SynthShape, SynthError> {
    let c = class(&shape.class).ok_or_else(|| SynthError::UnknownClass(shape.class.clone()))?;
    let t = strength.clamp(1, 5) as f64 / 5.0;
    let mut rng = stream(
        seed,
        c.name,
        shape.pose as u64,
        0xa271_c0de ^ strength as u64,
    );
    let opts = SynthOptions {
        resolution: shape.resolution,
        max_attempts,
        ..Default::default()
    };
    first_valid(c, shape.pose, &opts, |_| {
        let target = draw(&mut rng, c.params);
        shape
            .params
            .iter()
            .zip(&target)
            .map(|(a, b)| quantise(a + t * (b - a)))
            .collect()
    })
}

/// The finest grid the mesher takes (cells across a class's nominal size; 126 gives about
/// 20k vertices, 1000 over a million). `--resolution 100000000` once panicked in the mesher.
pub const MAX_RESOLUTION: usize = 1000;
/// The most vertices a shape may be fitted to ([`SynthOptions::target_vertices`]).
pub const MAX_VERTICES: usize = 1_000_000;
/// The most poses per class (`--poses 100000000000` once aborted on its allocation).
pub const MAX_POSES: usize = 10_000;

/// Generates every (class, pose) of `opts`, in class order then pose order.
pub fn generate(opts: &SynthOptions) -> Result<Vec<SynthShape>, SynthError> {
    generate_with(opts, &|_| {})
}

/// [`generate`], calling `done` after each shape (from worker threads, in any order) —
/// for a progress bar. Shapes are generated in parallel; the result does not depend on
/// the number of threads.
pub fn generate_with(
    opts: &SynthOptions,
    done: &(dyn Fn(&SynthShape) + Sync),
) -> Result<Vec<SynthShape>, SynthError> {
    let classes = resolve_classes(&opts.classes)?;
    if opts.poses > MAX_POSES {
        return Err(SynthError::TooMany {
            what: "poses per class",
            asked: opts.poses,
            most: MAX_POSES,
        });
    }
    let jobs: Vec<(&ClassDef, usize)> = classes
        .iter()
        .flat_map(|c| (0..opts.poses).map(move |p| (*c, p)))
        .collect();
    jobs.par_iter()
        .map(|&(c, p)| {
            let s = generate_one(c, p, opts)?;
            done(&s);
            Ok(s)
        })
        .collect()
}

/// The file name of a shape: `<class>-<pose, two digits>.<ext>`.
pub fn file_name(class: &str, pose: usize, format: MeshFormat) -> String {
    format!("{class}-{pose:02}.{}", format.extension())
}

/// One row of `synth.json`: enough to re-pose the shape later (articulation variants).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SynthRecord {
    /// Path relative to the collection root, '/' separated.
    pub path: String,
    /// Class.
    pub class: String,
    /// Pose index.
    pub pose: usize,
    /// Pose vector.
    pub params: Vec<f64>,
    /// Resolution used.
    pub resolution: usize,
    /// Vertex count.
    pub vertices: usize,
    /// Face count.
    pub faces: usize,
}

/// The collection manifest `synth.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SynthManifest {
    /// The options that made the collection.
    pub options: SynthOptions,
    /// File format.
    pub format: MeshFormat,
    /// One row per shape.
    pub shapes: Vec<SynthRecord>,
}

/// Name of the collection manifest written next to the class folders.
pub const MANIFEST: &str = "synth.json";

impl SynthRecord {
    /// The shape this row describes, re-meshed (for re-posing).
    pub fn to_shape(&self) -> Result<SynthShape, SynthError> {
        let c = class(&self.class).ok_or_else(|| SynthError::UnknownClass(self.class.clone()))?;
        Ok(SynthShape {
            class: self.class.clone(),
            pose: self.pose,
            params: self.params.clone(),
            resolution: self.resolution,
            mesh: mesh_pose(c, &self.params, self.resolution),
        })
    }
}

/// Writes `shapes` as `dir/<class>/<class>-<pose>.<ext>` plus `dir/synth.json`, and
/// returns the manifest. The folder name is the class label that ingest reads.
pub fn write_collection(
    dir: &Path,
    shapes: &[SynthShape],
    opts: &SynthOptions,
    format: MeshFormat,
) -> Result<SynthManifest, SynthError> {
    let io_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| SynthError::Io { path, source }
    };
    let mut rows = Vec::with_capacity(shapes.len());
    for s in shapes {
        let sub = dir.join(&s.class);
        std::fs::create_dir_all(&sub).map_err(io_err(&sub))?;
        let name = file_name(&s.class, s.pose, format);
        let path = sub.join(&name);
        io::write(&path, &s.mesh, format).map_err(io_err(&path))?;
        rows.push(SynthRecord {
            path: format!("{}/{}", s.class, name),
            class: s.class.clone(),
            pose: s.pose,
            params: s.params.clone(),
            resolution: s.resolution,
            vertices: s.mesh.vertex_count(),
            faces: s.mesh.face_count(),
        });
    }
    let manifest = SynthManifest {
        options: opts.clone(),
        format,
        shapes: rows,
    };
    let path = dir.join(MANIFEST);
    let json = serde_json::to_string_pretty(&manifest).expect("manifest serialises");
    std::fs::write(&path, json + "\n").map_err(io_err(&path))?;
    Ok(manifest)
}

/// Reads `dir/synth.json`, if the folder is a synthetic collection.
pub fn read_manifest(dir: &Path) -> Option<SynthManifest> {
    let text = std::fs::read_to_string(dir.join(MANIFEST)).ok()?;
    serde_json::from_str(&text).ok()
}

#[cfg(test)]
mod tests;
