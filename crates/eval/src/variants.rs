//! Variants: transformed copies of shapes, the queries of a robustness benchmark (the
//! transformation families of SHREC 2010's robust-retrieval track, plus the scale and
//! disjoint-part experiments of the published SI-HKS evaluation).
//!
//! Every [`Kind`] has strengths 1..=5 (5 the hardest) and is deterministic in its seed.
//! [`make`] transforms one mesh; [`write_variants`] transforms a whole collection and writes
//! each variant as a mesh file plus a manifest row (source, kind, strength, seed, path),
//! as `manifest.json` and `manifest.csv`.
//!
//! | kind | strength 1 → 5 |
//! |---|---|
//! | `scale` | global scale ×0.1, ×10, ×100, ×10⁴, ×10⁶ |
//! | `scale-down` | ×0.1, ×0.01, ×10⁻³, ×10⁻⁴, ×10⁻⁶ |
//! | `local-scale` | a geodesic disc of 10% of the area scaled ×1.2, ×1.4, ×1.6, ×1.8, ×2 |
//! | `bend` | along the principal axis by 30°, 60°, 90°, 135°, 180° |
//! | `twist` | about the principal axis by 45°, 90°, 180°, 270°, 360° |
//! | `articulation` | synthetic shapes re-posed, the pose moved 20..100% of the way to a new one |
//! | `noise` | Gaussian, σ = 0.05, 0.1, 0.2, 0.3, 0.5 × mean edge length, per coordinate |
//! | `shot-noise` | 0.5, 1, 2, 5, 10% of the vertices moved ±3 mean edges along the normal |
//! | `holes` | 1, 2, 4, 6, 8 holes of geodesic radius 0.04 √area |
//! | `micro-holes` | one-ring holes at 0.25, 0.5, 1, 2, 3% of the vertices |
//! | `partial` | a geodesic disc of 5, 10, 20, 30, 40% of the area removed |
//! | `subdivide` | midpoint 1→4 refinement of a region of 20..100% of the area (conforming) |
//! | `loop` | Loop subdivision, smoothing a region of 20..100% of the area (100% = plain Loop) |
//! | `decimate` | edge collapse (QEM) to 80, 60, 40, 25, 10% of the faces |
//! | `split` | cut by the plane through the centroid across the principal axis, both halves capped, moved apart by 2, 5, 10, 20, 50% of the length |
//! | `add-part` | a sphere of radius 5, 8, 12, 16, 20% of the bounding-box diagonal added beside the shape |
//!
//! ```
//! use heatseek_eval::variants::{make, Kind};
//! let cube = heatseek_mesh::subdivide::icosphere(2);
//! let big = make(&cube, Kind::Scale, 2, 7).unwrap(); // ×10
//! assert!((big.total_area() / cube.total_area() - 100.0).abs() < 1e-9);
//! ```

pub mod cut;
pub mod deform;
pub mod geom;
pub mod remesh;

use std::path::{Path, PathBuf};

use heatseek_descriptor::readable_factor;
use heatseek_mesh::TriMesh;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::synth::{self, MeshFormat};

/// A kind of variant.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// Global scale, both ways (0.1× to 10⁶×): beyond the library's τ window from 10⁴×
    /// on, where the query path rescales by a power of two.
    Scale,
    /// Global scale down to 10⁻⁶×.
    ScaleDown,
    /// One region scaled.
    LocalScale,
    /// Bent along the principal axis.
    Bend,
    /// Twisted about the principal axis.
    Twist,
    /// Re-posed (synthetic shapes only: needs the skeleton).
    Articulation,
    /// Gaussian vertex noise.
    Noise,
    /// A few vertices moved far along the normal.
    ShotNoise,
    /// A few holes.
    Holes,
    /// Many one-ring holes.
    MicroHoles,
    /// A region removed.
    Partial,
    /// Midpoint refinement of a region.
    Subdivide,
    /// Loop subdivision.
    Loop,
    /// Edge-collapse decimation.
    Decimate,
    /// Split into two closed parts by a plane, moved apart.
    Split,
    /// A separate small part added.
    AddPart,
}

impl Kind {
    /// Every kind, in report order.
    pub const ALL: [Kind; 16] = [
        Kind::Scale,
        Kind::ScaleDown,
        Kind::LocalScale,
        Kind::Bend,
        Kind::Twist,
        Kind::Articulation,
        Kind::Noise,
        Kind::ShotNoise,
        Kind::Holes,
        Kind::MicroHoles,
        Kind::Partial,
        Kind::Subdivide,
        Kind::Loop,
        Kind::Decimate,
        Kind::Split,
        Kind::AddPart,
    ];

    /// The kind's name on the command line and in manifests.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Scale => "scale",
            Kind::ScaleDown => "scale-down",
            Kind::LocalScale => "local-scale",
            Kind::Bend => "bend",
            Kind::Twist => "twist",
            Kind::Articulation => "articulation",
            Kind::Noise => "noise",
            Kind::ShotNoise => "shot-noise",
            Kind::Holes => "holes",
            Kind::MicroHoles => "micro-holes",
            Kind::Partial => "partial",
            Kind::Subdivide => "subdivide",
            Kind::Loop => "loop",
            Kind::Decimate => "decimate",
            Kind::Split => "split",
            Kind::AddPart => "add-part",
        }
    }

    /// The kind called `s` (see [`Kind::name`]).
    pub fn parse(s: &str) -> Option<Kind> {
        Kind::ALL.iter().copied().find(|k| k.name() == s.trim())
    }

    /// What strength `s` means for this kind, for manifests and reports ("×10", "90°").
    pub fn describe(self, s: u8) -> String {
        let i = (s.clamp(1, 5) - 1) as usize;
        match self {
            Kind::Scale => format!("×{}", readable_factor(SCALE[i])),
            Kind::ScaleDown => format!("×{}", readable_factor(SCALE_DOWN[i])),
            Kind::LocalScale => format!("region ×{}", LOCAL_SCALE[i]),
            Kind::Bend => format!("{}°", BEND_DEG[i]),
            Kind::Twist => format!("{}°", TWIST_DEG[i]),
            Kind::Articulation => format!("{}% towards a new pose", 20 * (i + 1)),
            Kind::Noise => format!("σ = {} mean edge", NOISE[i]),
            Kind::ShotNoise => format!("{}% of vertices", 100.0 * SHOT[i]),
            Kind::Holes => format!("{} holes", HOLES[i]),
            Kind::MicroHoles => format!("one-ring holes at {}% of the vertices", 100.0 * MICRO[i]),
            Kind::Partial => format!("{}% removed", 100.0 * PARTIAL[i]),
            Kind::Subdivide => format!("{}% of the area refined", 20 * (i + 1)),
            Kind::Loop => format!("{}% of the area smoothed", 20 * (i + 1)),
            Kind::Decimate => format!("{}% of the faces kept", 100.0 * DECIMATE[i]),
            Kind::Split => format!("halves {}% of the length apart", 100.0 * SPLIT_GAP[i]),
            Kind::AddPart => format!("sphere of {}% of the diagonal", 100.0 * ADD_RADIUS[i]),
        }
    }
}

impl std::fmt::Display for Kind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Global scale factors of [`Kind::Scale`], by strength: 1..3 inside the promised
/// 0.01×..100×, 4..5 far beyond it (the query path rescales them into the τ window).
pub const SCALE: [f64; 5] = [0.1, 10.0, 100.0, 1e4, 1e6];
/// Factors of [`Kind::ScaleDown`]: 3..5 beyond the promised range.
pub const SCALE_DOWN: [f64; 5] = [0.1, 0.01, 1e-3, 1e-4, 1e-6];
/// Factors of [`Kind::LocalScale`].
pub const LOCAL_SCALE: [f64; 5] = [1.2, 1.4, 1.6, 1.8, 2.0];
/// Angles of [`Kind::Bend`] (degrees).
pub const BEND_DEG: [f64; 5] = [30.0, 60.0, 90.0, 135.0, 180.0];
/// Angles of [`Kind::Twist`] (degrees).
pub const TWIST_DEG: [f64; 5] = [45.0, 90.0, 180.0, 270.0, 360.0];
/// σ of [`Kind::Noise`], in mean edge lengths.
pub const NOISE: [f64; 5] = [0.05, 0.1, 0.2, 0.3, 0.5];
/// Vertex fractions of [`Kind::ShotNoise`].
pub const SHOT: [f64; 5] = [0.005, 0.01, 0.02, 0.05, 0.1];
/// Shot amplitude in mean edge lengths.
pub const SHOT_AMPLITUDE: f64 = 3.0;
/// Hole counts of [`Kind::Holes`].
pub const HOLES: [usize; 5] = [1, 2, 4, 6, 8];
/// Hole radius of [`Kind::Holes`], in √area.
pub const HOLE_RADIUS: f64 = 0.04;
/// Hole counts of [`Kind::MicroHoles`], as fractions of the vertex count (at least 1).
pub const MICRO: [f64; 5] = [0.0025, 0.005, 0.01, 0.02, 0.03];

/// The number of micro-holes for a mesh of `vertices` vertices at strength `s`.
pub fn micro_hole_count(vertices: usize, s: u8) -> usize {
    ((MICRO[(s.clamp(1, 5) - 1) as usize] * vertices as f64).round() as usize).max(1)
}
/// Area fractions removed by [`Kind::Partial`].
pub const PARTIAL: [f64; 5] = [0.05, 0.1, 0.2, 0.3, 0.4];
/// Face fractions kept by [`Kind::Decimate`].
pub const DECIMATE: [f64; 5] = [0.8, 0.6, 0.4, 0.25, 0.1];
/// Gaps of [`Kind::Split`], in lengths along the principal axis.
pub const SPLIT_GAP: [f64; 5] = [0.02, 0.05, 0.1, 0.2, 0.5];
/// Sphere radii of [`Kind::AddPart`], in bounding-box diagonals.
pub const ADD_RADIUS: [f64; 5] = [0.05, 0.08, 0.12, 0.16, 0.2];
/// Area fraction of the region of [`Kind::LocalScale`].
pub const LOCAL_AREA: f64 = 0.1;

/// Why a variant could not be made.
#[derive(Debug, thiserror::Error)]
pub enum VariantError {
    /// Strength outside 1..=5.
    #[error("strength {0} is outside 1..5")]
    Strength(u8),
    /// The mesh has no faces.
    #[error("the mesh has no faces")]
    Empty,
    /// Articulation needs a skeleton, which only synthetic shapes have.
    #[error("articulation needs a skeleton: only shapes of a synthetic collection (with synth.json) can be re-posed")]
    NeedsSkeleton,
    /// The variant could not be made as asked.
    #[error("{kind} at strength {strength}: {reason}")]
    Failed {
        /// Kind.
        kind: Kind,
        /// Strength.
        strength: u8,
        /// Why.
        reason: String,
    },
    /// Generating a re-posed synthetic shape failed.
    #[error(transparent)]
    Synth(#[from] synth::SynthError),
    /// Reading a source mesh failed.
    #[error("{0}")]
    Load(String),
    /// Writing failed.
    #[error("writing {path}: {source}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
}

/// The random stream of one variant.
fn rng(kind: Kind, strength: u8, seed: u64) -> ChaCha8Rng {
    synth::stream(seed, kind.name(), strength as u64, 0x7a51_a7e5)
}

/// The variant of `mesh` of `kind` at `strength` (1..=5), deterministic in `seed`.
/// [`Kind::Articulation`] needs a skeleton and returns [`VariantError::NeedsSkeleton`]
/// here: use [`synth::repose`] (or [`write_variants`] on a synthetic collection).
pub fn make(mesh: &TriMesh, kind: Kind, strength: u8, seed: u64) -> Result<TriMesh, VariantError> {
    use rand::Rng;
    if !(1..=5).contains(&strength) {
        return Err(VariantError::Strength(strength));
    }
    if mesh.face_count() == 0 {
        return Err(VariantError::Empty);
    }
    let i = (strength - 1) as usize;
    let mut r = rng(kind, strength, seed);
    // Regions grow about one centre across strengths (nested, so stronger is more).
    let centre = {
        let mut c = rng(kind, 0, seed);
        c.random_range(0..mesh.vertex_count()) as u32
    };
    let fail = |reason: String| VariantError::Failed {
        kind,
        strength,
        reason,
    };
    let out = match kind {
        Kind::Scale => deform::scale(mesh, SCALE[i]),
        Kind::ScaleDown => deform::scale(mesh, SCALE_DOWN[i]),
        Kind::LocalScale => {
            let nb = geom::neighbours(mesh);
            let dist = geom::geodesic(mesh, &nb, centre);
            let radius = geom::radius_for_area(&dist, &geom::vertex_areas(mesh), LOCAL_AREA);
            deform::local_scale(mesh, centre, radius, LOCAL_SCALE[i])
        }
        Kind::Bend => {
            let side = if r.random::<bool>() { 1.0 } else { -1.0 };
            deform::bend(
                mesh,
                &geom::principal_frame(mesh),
                BEND_DEG[i].to_radians(),
                side,
            )
        }
        Kind::Twist => deform::twist(
            mesh,
            &geom::principal_frame(mesh),
            TWIST_DEG[i].to_radians(),
        ),
        Kind::Articulation => return Err(VariantError::NeedsSkeleton),
        Kind::Noise => deform::gaussian_noise(mesh, NOISE[i] * geom::mean_edge(mesh), &mut r),
        Kind::ShotNoise => {
            let count = ((SHOT[i] * mesh.vertex_count() as f64).round() as usize).max(1);
            deform::shot_noise(mesh, count, SHOT_AMPLITUDE * geom::mean_edge(mesh), &mut r)
        }
        Kind::Holes => {
            let radius = HOLE_RADIUS * mesh.total_area().sqrt();
            let (m, made) = cut::holes(mesh, HOLES[i], radius, &mut r);
            if made == 0 {
                return Err(fail(
                    "no place for a hole that keeps the shape in one piece".into(),
                ));
            }
            m
        }
        Kind::MicroHoles => {
            let (m, made) = cut::holes(
                mesh,
                micro_hole_count(mesh.vertex_count(), strength),
                0.0,
                &mut r,
            );
            if made == 0 {
                return Err(fail("no place for a hole".into()));
            }
            m
        }
        Kind::Partial => cut::partial(mesh, centre, PARTIAL[i]),
        Kind::Subdivide | Kind::Loop => {
            let fraction = 0.2 * strength as f64;
            let nb = geom::neighbours(mesh);
            let dist = geom::geodesic(mesh, &nb, centre);
            let radius = if strength == 5 {
                f64::INFINITY
            } else {
                geom::radius_for_area(&dist, &geom::vertex_areas(mesh), fraction)
            };
            if kind == Kind::Subdivide {
                let region: Vec<bool> = mesh
                    .faces
                    .iter()
                    .map(|f| f.iter().any(|&u| dist[u as usize] <= radius))
                    .collect();
                remesh::refine_region(mesh, &region)
            } else {
                // Full Loop weight inside the region, fading out over 20% of its radius.
                let w: Vec<f64> = dist
                    .iter()
                    .map(|&d| {
                        if radius.is_infinite() || d <= 0.8 * radius {
                            1.0
                        } else if d >= radius {
                            0.0
                        } else {
                            (radius - d) / (0.2 * radius)
                        }
                    })
                    .collect();
                remesh::loop_subdivide(mesh, &w)
            }
        }
        Kind::Decimate => {
            let target = (DECIMATE[i] * mesh.face_count() as f64).round() as usize;
            remesh::decimate(mesh, target)
        }
        Kind::Split => {
            let frame = geom::principal_frame(mesh);
            let (lo, hi) = mesh
                .positions
                .iter()
                .map(|p| frame.local(*p)[0])
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
                    (a.min(t), b.max(t))
                });
            cut::split(mesh, &frame, SPLIT_GAP[i] * (hi - lo))
        }
        Kind::AddPart => {
            let (lo, hi) = mesh.bounding_box().ok_or(VariantError::Empty)?;
            let diag = heatseek_mesh::norm(heatseek_mesh::sub(hi, lo));
            cut::add_part(
                mesh,
                &geom::principal_frame(mesh),
                ADD_RADIUS[i] * diag,
                0.1 * diag,
            )
        }
    };
    if out.face_count() == 0 {
        return Err(fail("nothing left".into()));
    }
    if out.positions.iter().flatten().any(|x| !x.is_finite()) {
        return Err(fail("non-finite coordinates".into()));
    }
    Ok(out)
}

/// One variant written by [`write_variants`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VariantRow {
    /// Source shape, relative to the collection root ('/' separated).
    pub source: String,
    /// Class of the source.
    pub class: String,
    /// Kind name.
    pub kind: Kind,
    /// Strength 1..=5.
    pub strength: u8,
    /// Seed the variant was made with.
    pub seed: u64,
    /// The variant file, relative to the output folder ('/' separated).
    pub path: String,
    /// What the strength meant ("×10").
    pub note: String,
    /// Vertex count.
    pub vertices: usize,
    /// Face count.
    pub faces: usize,
}

/// A variant that could not be made (the reason says why).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Skipped {
    /// Source shape.
    pub source: String,
    /// Kind.
    pub kind: Kind,
    /// Strength.
    pub strength: u8,
    /// Why.
    pub reason: String,
}

/// `manifest.json` of a variants folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VariantManifest {
    /// The collection the sources came from (as given).
    pub collection: String,
    /// Base seed.
    pub seed: u64,
    /// Variants written, in (source, kind, strength) order.
    pub variants: Vec<VariantRow>,
    /// Variants that could not be made.
    pub skipped: Vec<Skipped>,
}

/// What [`write_variants`] should make.
#[derive(Clone, Debug, PartialEq)]
pub struct VariantOptions {
    /// Kinds, in order.
    pub kinds: Vec<Kind>,
    /// Strengths (each 1..=5).
    pub strengths: Vec<u8>,
    /// Base seed.
    pub seed: u64,
    /// Output mesh format.
    pub format: MeshFormat,
    /// Only the sources whose relative path is listed (all when empty).
    pub only: Vec<String>,
    /// When not empty: exactly these (source, kind, strength) variants, instead of every
    /// kind at every strength (`kinds`, `strengths` and `only` are then ignored).
    pub picks: Vec<(String, Kind, u8)>,
}

impl Default for VariantOptions {
    fn default() -> Self {
        Self {
            kinds: Kind::ALL.to_vec(),
            strengths: vec![1, 2, 3, 4, 5],
            seed: 0,
            format: MeshFormat::Ply,
            only: Vec::new(),
            picks: Vec::new(),
        }
    }
}

/// The seed of the variant of `source`: the base seed mixed with the source path, so every
/// shape gets its own holes and noise, reproducibly.
pub fn variant_seed(seed: u64, source: &str) -> u64 {
    synth::stream(seed, source, 0, 0x5eed).get_seed()[..8]
        .iter()
        .fold(0u64, |acc, &b| acc << 8 | b as u64)
}

/// The project's variant generator for one collection: [`make`] for every kind, plus
/// articulation of the shapes listed in the collection's `synth.json`.
#[derive(Clone, Debug, Default)]
pub struct Generator {
    synth: Option<synth::SynthManifest>,
}

impl Generator {
    /// A generator for the collection at `root` (reads `root/synth.json` if there is one).
    pub fn new(root: &Path) -> Generator {
        Generator {
            synth: synth::read_manifest(root),
        }
    }

    /// Whether `source` (relative path) can be re-posed.
    pub fn has_skeleton(&self, source: &str) -> bool {
        self.record(source).is_some()
    }

    fn record(&self, source: &str) -> Option<&synth::SynthRecord> {
        self.synth
            .as_ref()?
            .shapes
            .iter()
            .find(|r| r.path == source)
    }

    /// The variant of `mesh` (the collection's shape `source`) of `kind` at `strength`.
    pub fn make(
        &self,
        mesh: &TriMesh,
        source: &str,
        kind: Kind,
        strength: u8,
        seed: u64,
    ) -> Result<TriMesh, VariantError> {
        if kind != Kind::Articulation {
            return make(mesh, kind, strength, seed);
        }
        if !(1..=5).contains(&strength) {
            return Err(VariantError::Strength(strength));
        }
        let rec = self.record(source).ok_or(VariantError::NeedsSkeleton)?;
        let shape = synth::SynthShape {
            class: rec.class.clone(),
            pose: rec.pose,
            params: rec.params.clone(),
            resolution: rec.resolution,
            mesh: TriMesh::default(),
        };
        Ok(synth::repose(&shape, strength, seed, 24)?.mesh)
    }
}

impl crate::runner::VariantMaker for Generator {
    fn kinds(&self) -> Vec<String> {
        Kind::ALL
            .iter()
            .filter(|k| **k != Kind::Articulation || self.synth.is_some())
            .map(|k| k.name().to_string())
            .collect()
    }

    fn make(
        &self,
        mesh: &TriMesh,
        source: &crate::runner::LabelledShape,
        kind: &str,
        strength: u8,
        seed: u64,
    ) -> Result<TriMesh, String> {
        let k = Kind::parse(kind).ok_or_else(|| format!("unknown variant kind {kind:?}"))?;
        Generator::make(self, mesh, &source.path, k, strength, seed).map_err(|e| e.to_string())
    }
}

/// Mesh files under `root` (sorted by relative path) with their class: the first folder
/// under the root, or for a file directly in the root its name without a trailing number.
pub fn collection_files(root: &Path) -> Result<Vec<(String, String, PathBuf)>, VariantError> {
    let shapes =
        crate::runner::scan_collection(root).map_err(|e| VariantError::Load(e.to_string()))?;
    Ok(shapes
        .into_iter()
        .map(|s| (s.path, s.class, s.file))
        .collect())
}

/// Makes every (source, kind, strength) of `opts` for the collection at `collection` and
/// writes `out/<class>/<stem>--<kind>-<strength>.<ext>`, `out/manifest.json` and
/// `out/manifest.csv`. Sources are read with `heatseek_mesh::load` (validated and
/// repaired). Variants that cannot be made are listed in the manifest's `skipped`;
/// an unreadable source is an error. `done` is called after each source (for progress).
pub fn write_variants(
    collection: &Path,
    out: &Path,
    opts: &VariantOptions,
    done: &(dyn Fn(&str) + Sync),
) -> Result<VariantManifest, VariantError> {
    for &s in opts.strengths.iter().chain(opts.picks.iter().map(|p| &p.2)) {
        if !(1..=5).contains(&s) {
            return Err(VariantError::Strength(s));
        }
    }
    let generator = Generator::new(collection);
    let mut files = collection_files(collection)?;
    if !opts.picks.is_empty() {
        for (src, _, _) in &opts.picks {
            if !files.iter().any(|(rel, _, _)| rel == src) {
                return Err(VariantError::Load(format!(
                    "{src}: no such mesh in {}",
                    collection.display()
                )));
            }
        }
        files.retain(|(rel, _, _)| opts.picks.iter().any(|p| &p.0 == rel));
    } else if !opts.only.is_empty() {
        files.retain(|(rel, _, _)| opts.only.contains(rel));
    }
    let io_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| VariantError::Io { path, source }
    };
    std::fs::create_dir_all(out).map_err(io_err(out))?;
    type SourceResult = Result<(Vec<VariantRow>, Vec<Skipped>), VariantError>;
    let per_source: Vec<SourceResult> = files
        .par_iter()
        .map(|(rel, class, file)| {
            let (mesh, _) =
                heatseek_mesh::load(file).map_err(|e| VariantError::Load(e.to_string()))?;
            let stem = Path::new(rel)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| rel.clone());
            let seed = variant_seed(opts.seed, rel);
            let dir = out.join(class);
            std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
            let mut rows = Vec::new();
            let mut skipped = Vec::new();
            let todo: Vec<(Kind, u8)> = if opts.picks.is_empty() {
                opts.kinds
                    .iter()
                    .flat_map(|&k| opts.strengths.iter().map(move |&s| (k, s)))
                    .collect()
            } else {
                opts.picks
                    .iter()
                    .filter(|p| &p.0 == rel)
                    .map(|p| (p.1, p.2))
                    .collect()
            };
            {
                for (kind, strength) in todo {
                    match generator.make(&mesh, rel, kind, strength, seed) {
                        Ok(v) => {
                            let name = format!(
                                "{stem}--{}-{strength}.{}",
                                kind.name(),
                                opts.format.extension()
                            );
                            let path = dir.join(&name);
                            synth::io::write(&path, &v, opts.format).map_err(io_err(&path))?;
                            rows.push(VariantRow {
                                source: rel.clone(),
                                class: class.clone(),
                                kind,
                                strength,
                                seed,
                                path: format!("{class}/{name}"),
                                note: kind.describe(strength),
                                vertices: v.vertex_count(),
                                faces: v.face_count(),
                            });
                        }
                        Err(e) => skipped.push(Skipped {
                            source: rel.clone(),
                            kind,
                            strength,
                            reason: e.to_string(),
                        }),
                    }
                }
            }
            done(rel);
            Ok((rows, skipped))
        })
        .collect();
    let mut manifest = VariantManifest {
        collection: collection.to_string_lossy().into_owned(),
        seed: opts.seed,
        variants: Vec::new(),
        skipped: Vec::new(),
    };
    for r in per_source {
        let (rows, skipped) = r?;
        manifest.variants.extend(rows);
        manifest.skipped.extend(skipped);
    }
    let json = serde_json::to_string_pretty(&manifest).expect("manifest serialises");
    let jp = out.join("manifest.json");
    std::fs::write(&jp, json + "\n").map_err(io_err(&jp))?;
    let mut csv = String::from("source,class,kind,strength,seed,path,note,vertices,faces\n");
    for r in &manifest.variants {
        csv.push_str(&format!(
            "{},{},{},{},{},{},\"{}\",{},{}\n",
            r.source, r.class, r.kind, r.strength, r.seed, r.path, r.note, r.vertices, r.faces
        ));
    }
    let cp = out.join("manifest.csv");
    std::fs::write(&cp, csv).map_err(io_err(&cp))?;
    Ok(manifest)
}

/// Reads `dir/manifest.json` written by [`write_variants`].
pub fn read_manifest(dir: &Path) -> Result<VariantManifest, VariantError> {
    let p = dir.join("manifest.json");
    let text = std::fs::read_to_string(&p).map_err(|source| VariantError::Io {
        path: p.clone(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|e| VariantError::Load(format!("{}: {e}", p.display())))
}

#[cfg(test)]
mod tests;
