//! Per-component spectra: each connected part of a mesh gets its own eigenpairs.
//!
//! Heat never crosses between connected components, so the exact heat kernel of a mesh is
//! block-diagonal over its parts. A solver asked for the K smallest eigenpairs of the
//! whole mesh, however, hands out those K slots between the parts by eigenvalue: scale one
//! part and its share of the slots changes, and the *other* part's truncated HKS (and so
//! its SI-HKS) changes with it. refpy measured 0.14 relative change on an untouched box
//! when only the sphere above it was scaled by 2 (the sphere's share moved from 36 to 66
//! of 100). Decomposing each component on its own — its own K pairs (capped by its size)
//! and its own zero mode — removes that coupling; `tests/disjoint.rs` shows both sides.

use std::borrow::Cow;

use heatseek_mesh::{connected_components, PointCloud, ShapeRef, TriMesh};
use heatseek_spectral::{eigs, EigOptions, Eigenpairs, LaplacianKind, MassKind};
use serde::{Deserialize, Serialize};

use crate::refine::Refinement;
use crate::DescriptorError;

/// Components with fewer vertices than this get no spectrum (see
/// [`SpectrumParams::min_component_vertices`]).
///
/// Why 50: a part that small has at most 50 eigenpairs, its SI-HKS is built from a
/// handful of modes and is dominated by how it happens to be triangulated, and such parts
/// in real data are mostly debris (loose triangles, screws, floating scan fragments).
/// Measured (`small_sphere_resolution` in `tests/disjoint.rs`): the mean SI-HKS of an
/// icosphere against the 642-vertex one differs by 0.39 at 12 vertices, 0.19 at 42 and
/// 0.06 at 162 (relative); 0.19 is already as far as two random vertices of the cat are
/// from each other (0.2–0.3, the pose test). 50 drops the 42-vertex level and keeps 162.
pub const DEFAULT_MIN_COMPONENT_VERTICES: usize = 50;

/// How a mesh's eigenpairs are computed. Serialised into the index.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SpectrumParams {
    /// Eigenpairs per component, capped at the component's vertex count and trimmed so no
    /// degenerate eigenspace is cut ([`whole_eigenspaces`]). 100 by default:
    /// the paper's and refpy's choice; more pairs extend the informative τ band to smaller t.
    pub k: usize,
    /// Lumped mass matrix (barycentric by default, as `igl-bary`); for the cotangent
    /// Laplacian only.
    pub mass: MassKind,
    /// Which Laplacian: the cotangent one of the mesh as given (default), or Sharp &
    /// Crane's robust Laplacian (non-manifold meshes, soups, slivers; all weights ≥ 0).
    pub laplacian: LaplacianKind,
    /// Decompose each connected component on its own (default true). Switching it off
    /// reproduces the shared-K behaviour of published pipelines, for the test that shows
    /// why it is on.
    pub per_component: bool,
    /// Components with fewer vertices than this (or without area) get no eigenpairs:
    /// their vertices' descriptors are all zero and flagged invalid
    /// ([`crate::Descriptors::valid`]), never NaN. See [`DEFAULT_MIN_COMPONENT_VERTICES`].
    pub min_component_vertices: usize,
    /// Coarse components are subdivided (midpoint, surface unchanged) until they have at
    /// least `min_component_vertices` vertices and `refine_faces` × (their share of the
    /// shape's area) faces ([`crate::refine`]); 0 switches refinement off (then a
    /// component under `min_component_vertices` is simply left out, as before).
    pub refine_faces: usize,
    /// With refinement on, a component is noise (left out, and counted in
    /// [`ShapeSpectrum::refinement`]) only when it is under `min_component_vertices`
    /// vertices *and* under this share of the shape's area.
    pub noise_area_fraction: f64,
    /// Implicit fairing before anything else (but spikes, [`despiked`]): one backward-Euler
    /// step of mean-curvature flow of length `fairing` × each connected component's surface
    /// area, under `laplacian` ([`heatseek_spectral::implicit_fairing`]), and a second when
    /// the faired mesh is still very noisy ([`VERY_NOISY_BALANCE`]); 0 (the default, also an
    /// index's) describes the mesh as given. 1e-4 removes vertex noise and spikes, the
    /// detail the heat kernel's small times see most, but costs clean shapes of similar
    /// classes (docs/passes.md, sixth pass: noise 0.81 → 0.95 on the shared poses,
    /// leave-one-out 0.997 → 0.981) when every mesh gets it; see `fairing_only_noisy`.
    pub fairing: f64,
    /// Fair only a mesh that looks noisy ([`crate::roughness::looks_noisy`]: it bends both
    /// ways about equally) once its spikes are put back ([`despiked`]), not a smooth one;
    /// a point cloud, which has no faces to judge,
    /// is not faired. An index's default (with `fairing` 1e-4): noisy queries are
    /// denoised, clean shapes are described as given. [`SpectrumParams::for_shape`]
    /// resolves it for one shape.
    #[serde(default)]
    pub fairing_only_noisy: bool,
}

impl SpectrumParams {
    /// The parameters `shape` is described with: `fairing_only_noisy` decided for it
    /// (the step kept when it looks noisy, 0 when not) and then off. A cache keyed by
    /// the result shares entries with the explicit settings.
    pub fn for_shape<'a>(&self, shape: impl Into<ShapeRef<'a>>) -> SpectrumParams {
        if !self.fairing_only_noisy {
            return self.clone();
        }
        match shape.into() {
            ShapeRef::Mesh(m) => self.for_despiked(&despiked(m)),
            ShapeRef::Cloud(_) => self.resolved(false),
        }
    }

    /// [`SpectrumParams::for_shape`] for a mesh whose spikes are already put back: it is
    /// judged as it will be faired. Judged with its spikes, a mesh most of whose shot
    /// noise the spike rule takes out was still faired, and a lion faired smooth
    /// resembles a cat (a second generator's shot noise: mAP 0.979 judged after despiking,
    /// 0.918 before; docs/passes.md, twenty-second pass).
    fn for_despiked(&self, mesh: &TriMesh) -> SpectrumParams {
        if !self.fairing_only_noisy {
            return self.clone();
        }
        self.resolved(crate::roughness::looks_noisy(mesh))
    }

    /// `fairing_only_noisy` resolved for a shape already judged (`noisy`: whether
    /// `roughness::looks_noisy` holds), as [`SpectrumParams::for_shape`] would.
    pub fn resolved(&self, noisy: bool) -> SpectrumParams {
        let mut p = self.clone();
        if p.fairing_only_noisy {
            if !noisy {
                p.fairing = 0.0;
            }
            p.fairing_only_noisy = false;
        }
        p
    }
}

/// Default [`SpectrumParams::refine_faces`]. Measured (`tests/coarse.rs`, against the same
/// flat-faced surface subdivided to 24578 / 10242 vertices; max relative error):
///
/// | target faces | cube (8 v) → | λ1..10 | λ1..30 | icosahedron (12 v) → | λ1..10 | λ1..30 |
/// |---|---|---|---|---|---|---|
/// | 500 | 386 v | 3.1% | 7.2% | 642 v | 1.5% | 4.1% |
/// | **1000** | 1538 v | 0.75% | 1.8% | 642 v | 1.5% | 4.1% |
/// | 2000 | 1538 v | 0.75% | 1.8% | 2562 v | 0.30% | 0.82% |
/// | 4000 | 6146 v | 0.15% | 0.35% | 2562 v | 0.30% | 0.82% |
///
/// 1000 keeps a refined shape under ~4000 faces (a 50–250 ms eigensolve) and leaves every
/// mesh with 1000 faces or more exactly as it was.
pub const DEFAULT_REFINE_FACES: usize = 1000;

/// Default [`SpectrumParams::noise_area_fraction`]: 1% of the area.
pub const DEFAULT_NOISE_AREA_FRACTION: f64 = 0.01;

impl Default for SpectrumParams {
    fn default() -> Self {
        Self {
            k: 100,
            mass: MassKind::default(),
            laplacian: LaplacianKind::default(),
            per_component: true,
            min_component_vertices: DEFAULT_MIN_COMPONENT_VERTICES,
            refine_faces: DEFAULT_REFINE_FACES,
            noise_area_fraction: DEFAULT_NOISE_AREA_FRACTION,
            fairing: 0.0,
            fairing_only_noisy: false,
        }
    }
}

/// The eigenpairs of one connected component (or of the whole mesh when
/// `per_component` is off).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ComponentSpectrum {
    /// The component's vertices (ids in the whole mesh, ascending); row `i` of `vectors`
    /// belongs to `vertices[i]`.
    pub vertices: Vec<u32>,
    /// Eigenvalues, ascending (empty for a component that was too small).
    pub values: Vec<f64>,
    /// Eigenvectors, column-major `vertices.len() × values.len()`, mass-orthonormal.
    pub vectors: Vec<f64>,
    /// Surface area of the component (sum of its vertices' lumped mass).
    pub area: f64,
    /// True when the component was under `min_component_vertices` or had no area:
    /// no eigenpairs, zero descriptors, flagged invalid.
    pub too_small: bool,
}

impl ComponentSpectrum {
    /// Number of eigenpairs.
    pub fn k(&self) -> usize {
        self.values.len()
    }

    /// Eigenvalues with the zero modes made exactly zero: values below `1e-8 · λ_max`
    /// (and negative round-off) become 0. A λ0 of 3e-13 at t = 2^25 would otherwise be the
    /// whole SI-HKS signal (DESIGN.md, "The τ window").
    pub fn clamped_values(&self) -> Vec<f64> {
        let top = self.values.iter().cloned().fold(0.0_f64, f64::max);
        self.values
            .iter()
            .map(|&l| {
                if l < ZERO_REL * top || l < 0.0 {
                    0.0
                } else {
                    l
                }
            })
            .collect()
    }

    /// The smallest non-zero eigenvalue (after [`Self::clamped_values`]); `None` when
    /// there is none.
    pub fn first_nonzero(&self) -> Option<f64> {
        self.clamped_values().into_iter().find(|&l| l > 0.0)
    }
}

/// Relative threshold below which an eigenvalue is a zero mode (as refpy: 1e-8 · λ_k).
pub const ZERO_REL: f64 = 1e-8;

/// The spectrum of a whole mesh, as the descriptor functions need it. Serialisable so
/// ingest can cache it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShapeSpectrum {
    /// Vertex count of the mesh.
    pub n_vertices: usize,
    /// One entry per connected component (one entry when `per_component` is off), in the
    /// order of `heatseek_mesh::connected_components`.
    pub components: Vec<ComponentSpectrum>,
    /// Lumped mass (area) per vertex: the weight of each vertex's descriptor in a bag.
    pub vertex_area: Vec<f64>,
    /// What [`crate::refine::prepare`] did before the decomposition: coarse components
    /// subdivided (then `n_vertices` counts the added vertices too, appended after the
    /// mesh's own), noise components left out.
    pub refinement: Refinement,
}

impl ShapeSpectrum {
    /// Component index of every vertex (`u32::MAX` for a vertex in no component entry,
    /// which [`spectrum`] never produces).
    pub fn vertex_component(&self) -> Vec<u32> {
        let mut out = vec![u32::MAX; self.n_vertices];
        for (c, comp) in self.components.iter().enumerate() {
            for &v in &comp.vertices {
                out[v as usize] = c as u32;
            }
        }
        out
    }

    /// Total eigenpair count over all components.
    pub fn total_pairs(&self) -> usize {
        self.components.iter().map(|c| c.k()).sum()
    }

    /// The spectrum of the mesh scaled by 2^`k`, without a second eigensolve: λ·4^−k,
    /// φ·2^−k, areas·4^k. Multiplying by a power of two is exact, and [`spectrum`]
    /// solves every part at unit area anyway, so this gives the same bits as
    /// `spectrum(mesh × 2^k)` (tested) for any k whose results stay finite and normal.
    pub fn scale_pow2(&mut self, k: i32) {
        let lam = |x: &mut f64| *x = mul_pow2(*x, -2 * k);
        let area = |x: &mut f64| *x = mul_pow2(*x, 2 * k);
        for c in &mut self.components {
            c.values.iter_mut().for_each(lam);
            c.vectors.iter_mut().for_each(|x| *x = mul_pow2(*x, -k));
            area(&mut c.area);
        }
        self.vertex_area.iter_mut().for_each(area);
    }
}

/// x·2^n, exact while the result is a normal number (in steps, so n may exceed ±1022).
fn mul_pow2(mut x: f64, mut n: i32) -> f64 {
    const STEP: i32 = 1000;
    while n > STEP {
        x *= 2f64.powi(STEP);
        n -= STEP;
    }
    while n < -STEP {
        x *= 2f64.powi(-STEP);
        n += STEP;
    }
    x * 2f64.powi(n)
}

/// Computes the eigenpairs of a mesh or a point cloud (`&TriMesh`, `&PointCloud` and
/// `&Shape` all convert): per connected component when `params.per_component` (each its
/// own `min(k, n_c)` pairs and its own zero mode), else one shared set of `k`.
///
/// A mesh is refined first ([`crate::refine`]) and gets `params.laplacian`. A point cloud
/// gets the point-cloud Laplacian (`heatseek_spectral::cloud`: local Delaunay
/// triangulations of each point's `heatseek_mesh::cloud::CLOUD_NEIGHBOURS` nearest
/// neighbours, through the robust Laplacian, whatever `params.laplacian` says); its
/// components are those of the union of the local triangles (points joined through a
/// shared local triangle), and it is never refined. See [`surface`].
///
/// Components under `params.min_component_vertices` vertices, or without area, get no
/// eigenpairs (`too_small`); their descriptors are zero and flagged invalid. Errors: an
/// empty mesh, non-finite positions, face indices out of range, or a solver failure on a
/// component (named by its index and size).
pub fn spectrum<'a>(
    shape: impl Into<ShapeRef<'a>>,
    params: &SpectrumParams,
) -> Result<ShapeSpectrum, DescriptorError> {
    let surf = surface(shape, params)?;
    decompose(&surf, params)
}

/// What [`spectrum`] decomposes: the triangles, which operator, and what was done first.
#[derive(Clone, Debug)]
pub struct Surface<'a> {
    /// A mesh: the refined mesh ([`crate::refine::prepare`]). A point cloud: the union of
    /// its local triangulations over its points (`heatseek_spectral::cloud::union_mesh`),
    /// each triangle as often as it was found.
    pub mesh: Cow<'a, TriMesh>,
    /// True for a point cloud (operator: `heatseek_spectral::cloud::laplacian_of_union`).
    pub cloud: bool,
    /// What the refinement did (nothing, for a cloud).
    pub refinement: Refinement,
    /// Noise components, in `connected_components(&mesh)` order (none for a cloud).
    pub noise: Vec<bool>,
}

impl Surface<'_> {
    /// Surface area of face `f` of [`Self::mesh`] as the operator counts it: a third of
    /// the triangle for a cloud's union (which covers the surface about three times).
    pub fn face_area(&self, f: usize) -> f64 {
        let a = self.mesh.face_area(f);
        if self.cloud {
            a / 3.0
        } else {
            a
        }
    }
}

/// `mesh` with its spikes put back ([`heatseek_mesh::spikes`]): the mesh [`spectrum`]
/// describes and [`SpectrumParams::for_shape`] judges. Borrowed when it has none, so a
/// clean mesh is described exactly as given.
pub fn despiked(mesh: &TriMesh) -> Cow<'_, TriMesh> {
    let (clean, moved) = heatseek_mesh::spikes::remove(mesh);
    if moved == 0 {
        Cow::Borrowed(mesh)
    } else {
        Cow::Owned(clean)
    }
}

/// The triangles [`spectrum`] decomposes (see [`Surface`]); ingest's Weyl estimate reads
/// the same. Errors as [`spectrum`]'s, before any eigensolve.
pub fn surface<'a>(
    shape: impl Into<ShapeRef<'a>>,
    params: &SpectrumParams,
) -> Result<Surface<'a>, DescriptorError> {
    let shape = shape.into();
    match shape {
        ShapeRef::Mesh(given) => {
            check_mesh(given)?;
            let mesh = despiked(given);
            let params = &params.for_despiked(&mesh);
            let mesh = if params.fairing > 0.0 {
                Cow::Owned(fair_while_noisy(&mesh, params))
            } else {
                mesh
            };
            let (mesh, refinement, noise) = match mesh {
                Cow::Borrowed(m) => crate::refine::prepare(m, params)?,
                Cow::Owned(m) => {
                    let (refined, refinement, noise) = crate::refine::prepare(&m, params)?;
                    let refined = match refined {
                        Cow::Owned(r) => Some(r),
                        Cow::Borrowed(_) => None,
                    };
                    (Cow::Owned(refined.unwrap_or(m)), refinement, noise)
                }
            };
            Ok(Surface {
                mesh,
                cloud: false,
                refinement,
                noise,
            })
        }
        ShapeRef::Cloud(cloud) => {
            let params = &params.for_shape(shape);
            let mut surf = cloud_surface(cloud)?;
            if params.fairing > 0.0 {
                let faired = fair(&surf.mesh, params.fairing, |m| {
                    heatseek_spectral::cloud::laplacian_of_union(m)
                });
                surf.mesh = Cow::Owned(faired);
            }
            Ok(surf)
        }
    }
}

/// The rules, beyond [`SpectrumParams`], that decide which mesh a spectrum describes —
/// the spike rule ([`heatseek_mesh::spikes::SPIKE_RATIO`],
/// [`heatseek_mesh::spikes::MIN_HEIGHT`]), the noise thresholds
/// ([`crate::roughness::NOISY_BALANCE`], [`VERY_NOISY_BALANCE`]) and that a mesh is judged
/// once its spikes are put back ([`SpectrumParams::for_shape`]) — as bytes for the keys of
/// caches of descriptions, so that a change of rule recomputes them.
pub fn surface_rules() -> Vec<u8> {
    let mut v = b"surface rules 2: judged despiked\0".to_vec();
    for x in [
        heatseek_mesh::spikes::SPIKE_RATIO,
        heatseek_mesh::spikes::MIN_HEIGHT,
        crate::roughness::NOISY_BALANCE,
        VERY_NOISY_BALANCE,
    ] {
        v.extend_from_slice(&x.to_le_bytes());
    }
    v
}

/// A faired mesh whose bending balance ([`crate::roughness::bending_balance`]) is still
/// below this gets a second fairing step ([`fair_while_noisy`]). One step takes vertex noise
/// of up to half a mean edge (our generator's strongest) from a balance of about 0.01 to
/// 0.06–0.09 on the cat and horse poses; noise of one mean edge (a second generator's,
/// `tools/othergen`) stays at 0.008–0.043, and those meshes found their class at mAP 0.84
/// with one step, 1.00 with two. A second step for every mesh still under
/// [`crate::roughness::NOISY_BALANCE`] cost the poses' noise kinds (0.974 → 0.961).
pub const VERY_NOISY_BALANCE: f64 = 0.05;

/// `mesh` after one fairing step ([`fair`], under `params`' operator), and after a second
/// when it still bends both ways almost equally ([`VERY_NOISY_BALANCE`]). Never more:
/// four steps collapsed our strength-5 shot-noise meshes until the eigensolver failed.
fn fair_while_noisy(mesh: &TriMesh, params: &SpectrumParams) -> TriMesh {
    let build = |m: &TriMesh| params.laplacian.build(m, params.mass);
    let faired = fair(mesh, params.fairing, build);
    if crate::roughness::bending_balance(&faired).is_some_and(|b| b < VERY_NOISY_BALANCE) {
        return fair(&faired, params.fairing, build);
    }
    faired
}

/// `mesh` after one implicit fairing step under the operator `build` makes, each
/// connected component with a step of `fraction` × its own area (so, like its spectrum,
/// no part's fairing depends on another part's size: a shape with a ball beside it keeps
/// its own faired geometry). Each is solved at about unit area (a power-of-two scale,
/// undone exactly), so a part at any scale gets the same step.
fn fair(
    mesh: &TriMesh,
    fraction: f64,
    build: impl Fn(&TriMesh) -> heatseek_spectral::Laplacian,
) -> TriMesh {
    let mut out = mesh.clone();
    for vertices in connected_components(mesh).members() {
        let mut part = mesh.submesh(&vertices);
        if part.face_count() == 0 {
            continue;
        }
        let beta = unit_area_factor(part.total_area());
        if beta != 1.0 {
            heatseek_mesh::transform::scale(&mut part, beta);
        }
        let lap = build(&part);
        let area: f64 = lap.mass.iter().sum();
        let faired = heatseek_spectral::implicit_fairing(&part.positions, &lap, fraction * area);
        for (&v, p) in vertices.iter().zip(faired) {
            out.positions[v as usize] = p.map(|x| x / beta);
        }
    }
    out
}

fn cloud_surface(cloud: &PointCloud) -> Result<Surface<'static>, DescriptorError> {
    let n = cloud.len();
    if n == 0 {
        return Err(DescriptorError::Empty {
            vertices: 0,
            faces: 0,
        });
    }
    if let Some(i) = cloud
        .positions
        .iter()
        .position(|p| !p.iter().all(|x| x.is_finite()))
    {
        return Err(DescriptorError::NonFinite(i));
    }
    let union = heatseek_spectral::cloud::union_mesh(
        &cloud.positions,
        heatseek_mesh::cloud::CLOUD_NEIGHBOURS,
    );
    if union.face_count() == 0 {
        return Err(DescriptorError::NoSurface(format!(
            "nothing to describe: no local triangle could be built in the point cloud of {n} \
             points (too few, or all on a line)"
        )));
    }
    Ok(Surface {
        mesh: Cow::Owned(union),
        cloud: true,
        refinement: Refinement::default(),
        noise: Vec::new(),
    })
}

fn check_mesh(mesh: &TriMesh) -> Result<(), DescriptorError> {
    let n = mesh.vertex_count();
    if n == 0 || mesh.face_count() == 0 {
        return Err(DescriptorError::Empty {
            vertices: n,
            faces: mesh.face_count(),
        });
    }
    for (i, p) in mesh.positions.iter().enumerate() {
        if !p.iter().all(|x| x.is_finite()) {
            return Err(DescriptorError::NonFinite(i));
        }
    }
    for (f, face) in mesh.faces.iter().enumerate() {
        if let Some(&v) = face.iter().find(|&&v| v as usize >= n) {
            return Err(DescriptorError::BadIndex {
                face: f,
                vertex: v,
                n,
            });
        }
    }
    Ok(())
}

/// The per-component eigensolves of a [`Surface`].
fn decompose(
    surf: &Surface<'_>,
    params: &SpectrumParams,
) -> Result<ShapeSpectrum, DescriptorError> {
    let mesh: &TriMesh = &surf.mesh;
    let noise = &surf.noise;
    let n = mesh.vertex_count();
    let opts = EigOptions::default();
    let mut vertex_area = vec![0.0; n];
    let groups: Vec<Vec<u32>> = if params.per_component {
        connected_components(mesh).members()
    } else {
        vec![(0..n as u32).collect()]
    };
    let mut unusable = (0usize, 0usize); // (too small, no area)
    let mut components = Vec::with_capacity(groups.len());
    for (ci, vertices) in groups.into_iter().enumerate() {
        let mut sub = if params.per_component {
            mesh.submesh(&vertices)
        } else {
            mesh.clone()
        };
        let nc = vertices.len();
        // Solve at about unit area, by a power of two (exact in floating point, undone
        // exactly below): the solver sees the same numbers for a part at any scale.
        let area_scale = if surf.cloud { 1.0 / 3.0 } else { 1.0 };
        let beta = unit_area_factor(sub.total_area() * area_scale);
        if beta != 1.0 {
            heatseek_mesh::transform::scale(&mut sub, beta);
        }
        let b2 = beta * beta;
        let lap = if sub.face_count() > 0 && surf.cloud {
            Some(heatseek_spectral::cloud::laplacian_of_union(&sub))
        } else if sub.face_count() > 0 {
            Some(params.laplacian.build(&sub, params.mass))
        } else {
            None
        };
        let mass: Vec<f64> = lap
            .as_ref()
            .map(|l| l.mass.iter().map(|&m| m / b2).collect())
            .unwrap_or_else(|| vec![0.0; nc]);
        for (i, &v) in vertices.iter().enumerate() {
            vertex_area[v as usize] = mass[i];
        }
        let area: f64 = mass.iter().sum();
        let small = params.per_component
            && (nc < params.min_component_vertices || noise.get(ci).copied().unwrap_or(false));
        let has_area = lap.is_some() && area > 0.0 && area.is_finite();
        if small {
            unusable.0 += 1;
        } else if !has_area {
            unusable.1 += 1;
        }
        if small || !has_area {
            components.push(ComponentSpectrum {
                vertices,
                values: Vec::new(),
                vectors: Vec::new(),
                area,
                too_small: true,
            });
            continue;
        }
        let lap = lap.expect("checked above");
        // One pair beyond k tells whether the k-th sits inside a degenerate eigenspace.
        let k = params.k.min(nc);
        let pairs =
            eigs(&lap, (k + 1).min(nc), &opts).map_err(|source| DescriptorError::Spectral {
                component: ci,
                vertices: nc,
                source,
            })?;
        let keep = whole_eigenspaces(&pairs.values, k);
        let mut c = component_from_pairs(vertices, &pairs, keep, area);
        if beta != 1.0 {
            // λ of the mesh scaled by β is λ/β²; A-orthonormal φ scale by β.
            c.values.iter_mut().for_each(|l| *l *= b2);
            c.vectors.iter_mut().for_each(|x| *x *= beta);
        }
        components.push(c);
    }
    if components.iter().all(|c| c.too_small) {
        let (small, flat) = unusable;
        return Err(DescriptorError::NoSurface(if flat > 0 {
            format!(
                "nothing to describe: {flat} component(s) have no usable area (degenerate or \
                 overflowing faces){}",
                if small > 0 {
                    format!(
                        " and {small} are under {} vertices",
                        params.min_component_vertices
                    )
                } else {
                    String::new()
                }
            )
        } else if surf.cloud {
            format!(
                "nothing to describe: all {small} connected part(s) of the point cloud are \
                 under {} points (parts are points joined through their local triangles)",
                params.min_component_vertices
            )
        } else {
            format!(
                "nothing to describe: all {small} connected component(s) are under {} \
                 vertices (refinement is off)",
                params.min_component_vertices
            )
        }));
    }
    Ok(ShapeSpectrum {
        n_vertices: n,
        components,
        vertex_area,
        refinement: surf.refinement.clone(),
    })
}

/// The power of two β with β²·`area` in [1/2, 2): scaling a part by β is exact in
/// floating point (cotangent weights unchanged, masses × β² exactly), so solving the
/// scaled part and mapping back (λ·β², φ·β) changes nothing but the solver's conditioning.
/// Why: the eigensolver's tolerances see absolute numbers; measured, the cat scaled by 0.01
/// (area 3.5e-5) failed to converge (96 of 100 pairs after 300 restarts) while every scale
/// of it that this maps to unit area converges.
pub fn unit_area_factor(area: f64) -> f64 {
    if !(area > 0.0 && area.is_finite()) {
        return 1.0;
    }
    let e = -(area.log2() / 2.0).round();
    if e.abs() > 1000.0 {
        return 1.0;
    }
    2f64.powi(e as i32)
}

/// Relative gap below which two eigenvalues count as one eigenspace (see
/// [`whole_eigenspaces`]). Rounding splits exact degeneracies by ~1e-14 relative.
pub const DEGENERATE_GAP_REL: f64 = 1e-6;

/// How many of the ascending `values` to keep so that no eigenspace is cut: the largest
/// `m ≤ k` with a real gap between `values[m-1]` and `values[m]` (all of them when
/// `values.len() ≤ k`, i.e. the whole spectrum).
///
/// Why: a symmetric part (sphere, box, cylinder — common in CAD data) has degenerate
/// eigenvalues, and when the k-th pair falls inside such a cluster the truncated HKS
/// Σ_{i<k} e^{−λ_i t} φ_i² depends on which basis of the eigenspace the solver happened
/// to return — a rounding accident. Measured: the 162-vertex icosphere has a 5-fold
/// eigenvalue at indices 96..=100; cut at k = 100, the sphere scaled by 2 about another
/// centre changed its SI-HKS by 2.4e-3 (rounding picked another basis); trimmed to 96
/// pairs, by 2e-8 (`tests/disjoint.rs`).
pub fn whole_eigenspaces(values: &[f64], k: usize) -> usize {
    if values.len() <= k {
        return values.len();
    }
    let gap = |m: usize| {
        let (a, b) = (values[m - 1], values[m]);
        b - a > DEGENERATE_GAP_REL * b.abs().max(a.abs())
    };
    (1..=k).rev().find(|&m| gap(m)).unwrap_or(k)
}

fn component_from_pairs(
    vertices: Vec<u32>,
    pairs: &Eigenpairs,
    keep: usize,
    area: f64,
) -> ComponentSpectrum {
    let nc = pairs.vectors.nrows();
    let k = keep.min(pairs.vectors.ncols());
    let mut vectors = Vec::with_capacity(nc * k);
    for j in 0..k {
        vectors.extend_from_slice(pairs.vectors.col_as_slice(j));
    }
    ComponentSpectrum {
        vertices,
        values: pairs.values[..k].to_vec(),
        vectors,
        area,
        too_small: false,
    }
}

/// A one-component [`ShapeSpectrum`] from eigenpairs computed elsewhere (tests, cached
/// solves, synthetic spectra): `values` ascending, `vectors` column-major `n × k`.
pub fn spectrum_from_eigenpairs(
    values: Vec<f64>,
    vectors: Vec<f64>,
    vertex_area: Vec<f64>,
) -> ShapeSpectrum {
    let n = vertex_area.len();
    assert_eq!(vectors.len(), n * values.len(), "vectors must be n × k");
    let area = vertex_area.iter().sum();
    ShapeSpectrum {
        n_vertices: n,
        components: vec![ComponentSpectrum {
            vertices: (0..n as u32).collect(),
            values,
            vectors,
            area,
            too_small: false,
        }],
        vertex_area,
        refinement: Refinement::default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `mesh` with uniform noise of ±`amplitude` per coordinate (seeded).
    fn noisy(mesh: &TriMesh, amplitude: f64) -> TriMesh {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        let mut m = mesh.clone();
        for p in &mut m.positions {
            *p = p.map(|x| x + amplitude * rng.random_range(-1.0..1.0));
        }
        m
    }

    #[test]
    fn a_mesh_still_noisy_after_one_fairing_step_gets_a_second() {
        let params = SpectrumParams {
            fairing: 1e-4,
            ..Default::default()
        };
        let build = |m: &TriMesh| params.laplacian.build(m, params.mass);
        let sphere = heatseek_mesh::subdivide::icosphere(4); // edges ≈ 0.08
                                                             // After one step: noisy but not very (balance about 0.1); still very noisy.
        for (amplitude, steps) in [(0.04, 1), (0.08, 2)] {
            let m = noisy(&sphere, amplitude);
            assert!(crate::roughness::looks_noisy(&m), "amplitude {amplitude}");
            let once = fair(&m, params.fairing, build);
            let balance = crate::roughness::bending_balance(&once).unwrap();
            assert_eq!(steps == 2, balance < VERY_NOISY_BALANCE, "{balance}");
            let expected = if steps == 1 {
                once
            } else {
                fair(&once, params.fairing, build)
            };
            assert_eq!(
                fair_while_noisy(&m, &params),
                expected,
                "amplitude {amplitude}"
            );
        }
    }

    #[test]
    fn eigenspaces_are_kept_whole() {
        let v = [0.0, 1.0, 2.0, 2.0 + 1e-14, 2.0, 3.0];
        assert_eq!(whole_eigenspaces(&v, 3), 2); // index 2..=4 is one eigenspace
        assert_eq!(whole_eigenspaces(&v, 5), 5);
        assert_eq!(whole_eigenspaces(&v, 2), 2);
        assert_eq!(whole_eigenspaces(&v, 6), 6);
        assert_eq!(whole_eigenspaces(&v[..3], 5), 3);
    }
}
