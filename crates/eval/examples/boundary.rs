//! Experiment: does the mean of the Neumann and the Dirichlet heat kernel make the SI-HKS
//! of a surface with a cut closer to that of the whole surface?
//!
//! For a flat half-plane the Neumann kernel is the free one plus its mirror image across
//! the boundary and the Dirichlet kernel the free one minus it, so their mean is the
//! kernel of the surface that goes on. For each source mesh and each partial variant, the
//! SI-HKS (index settings) of the kept vertices is compared with the source's at the same
//! vertices (matched by position), Neumann alone against the mean.
//!
//!     cargo run --release -p heatseek-eval --example boundary -- MESH... [--kind partial] [--strengths 2,4]

use std::collections::HashMap;

use heatseek_descriptor::{sihks, spectrum, surface, ComponentSpectrum, ShapeSpectrum};
use heatseek_eval::variants::{make, Kind};
use heatseek_mesh::TriMesh;
use heatseek_spectral::{eigs_definite, laplacian::dirichlet, EigOptions};

fn boundary_vertices(m: &TriMesh) -> Vec<bool> {
    let mut count: HashMap<(u32, u32), u32> = HashMap::new();
    for f in &m.faces {
        for e in 0..3 {
            let (a, b) = (f[e], f[(e + 1) % 3]);
            *count.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    let mut out = vec![false; m.positions.len()];
    for ((a, b), c) in count {
        if c == 1 {
            out[a as usize] = true;
            out[b as usize] = true;
        }
    }
    out
}

/// A heat kernel as a weighted expansion: h(x, t) = Σ_i w_i e^{−λ_i t} φ_i(x)², in
/// component-local rows (n × terms, column-major).
struct Expansion {
    lam: Vec<f64>,
    w: Vec<f64>,
    phi: Vec<Vec<f64>>,
}

/// One component's Dirichlet pairs (zero on its boundary), k of them; None without a
/// boundary.
fn dirichlet_pairs(m: &TriMesh, vertices: &[u32], k: usize) -> Option<(Vec<f64>, Vec<Vec<f64>>)> {
    let fixed = boundary_vertices(m);
    if !vertices.iter().any(|&v| fixed[v as usize]) {
        return None;
    }
    let part = m.submesh(vertices);
    let lap = heatseek_spectral::laplacian(&part, heatseek_spectral::MassKind::Barycentric);
    let pf: Vec<bool> = vertices.iter().map(|&v| fixed[v as usize]).collect();
    let (dl, kept) = dirichlet(&lap, &pf);
    let ep = eigs_definite(&dl, k.min(dl.len()), &EigOptions::default()).ok()?;
    let vecs = (0..ep.values.len())
        .map(|j| {
            let mut v = vec![0.0; vertices.len()];
            for (i, &kv) in kept.iter().enumerate() {
                v[kv as usize] = ep.vectors[(i, j)];
            }
            v
        })
        .collect();
    Some((ep.values, vecs))
}

/// h_N − ½·e^{−μt}(h_N − h_D), μ = c / A: the mean of the two kernels at small times
/// (where the boundary's mirror image is what they differ by), Neumann at large times
/// (heat is conserved). c = 0: the plain mean; no Dirichlet pairs: Neumann.
fn blended(c: &ComponentSpectrum, d: Option<&(Vec<f64>, Vec<Vec<f64>>)>, cmu: f64) -> Expansion {
    let nc = c.vertices.len();
    let lam_n = c.clamped_values();
    let col = |j: usize| c.vectors[j * nc..(j + 1) * nc].to_vec();
    let mut e = Expansion {
        lam: Vec::new(),
        w: Vec::new(),
        phi: Vec::new(),
    };
    for (j, &l) in lam_n.iter().enumerate() {
        e.lam.push(l);
        e.w.push(1.0);
        e.phi.push(col(j));
    }
    if let Some((ld, vd)) = d {
        let mu = cmu / c.area;
        let top = lam_n
            .last()
            .copied()
            .unwrap_or(0.0)
            .min(ld.last().copied().unwrap_or(0.0));
        for (j, &l) in lam_n.iter().enumerate() {
            if l <= top {
                e.lam.push(l + mu);
                e.w.push(-0.5);
                e.phi.push(col(j));
            }
        }
        for (j, &l) in ld.iter().enumerate() {
            if l <= top {
                e.lam.push(l + mu);
                e.w.push(0.5);
                e.phi.push(vd[j].clone());
            }
        }
    }
    e
}

/// SI-HKS of every row of an expansion, as `sihks` computes it (analytic log-derivative
/// along τ, |DFT| at bins first_bin.., scaled by the step), by plain sums.
fn sihks_of(e: &Expansion, area: f64, p: &heatseek_descriptor::SiHksParams) -> Vec<Vec<f64>> {
    let taus = p.window.taus();
    let nt = taus.len();
    let t: Vec<f64> = taus.iter().map(|&tau| p.alpha.powf(tau) * area).collect();
    let ln_a = p.alpha.ln();
    let n = e.phi.first().map_or(0, |v| v.len());
    let mut out = vec![vec![0.0; p.bins]; n];
    let mut sig = vec![0.0; nt];
    for (i, row) in out.iter_mut().enumerate() {
        for j in 0..nt {
            let (mut h, mut num) = (0.0, 0.0);
            for q in 0..e.lam.len() {
                let x = e.w[q] * (-e.lam[q] * t[j]).exp() * e.phi[q][i] * e.phi[q][i];
                h += x;
                num += e.lam[q] * x;
            }
            let v = -ln_a * t[j] * (num / h);
            sig[j] = if v.is_finite() { v } else { 0.0 };
        }
        for (b, cell) in row.iter_mut().enumerate() {
            let f = (p.first_bin + b) as f64;
            let (mut re, mut im) = (0.0, 0.0);
            for (j, &x) in sig.iter().enumerate() {
                let ang = 2.0 * std::f64::consts::PI * f * j as f64 / nt as f64;
                re += x * ang.cos();
                im -= x * ang.sin();
            }
            *cell = p.window.step * re.hypot(im);
        }
    }
    out
}

/// Per-vertex SI-HKS of a shape (rows in mesh order) under one blend.
fn describe_blended(
    m: &TriMesh,
    s: &ShapeSpectrum,
    p: &heatseek_descriptor::SiHksParams,
    k: usize,
    cmu: Option<f64>,
    unit: Option<f64>,
) -> Vec<Vec<f64>> {
    let mut rows = vec![vec![0.0; p.bins]; s.n_vertices];
    for c in &s.components {
        if c.too_small {
            continue;
        }
        let d = cmu.and_then(|_| dirichlet_pairs(m, &c.vertices, k));
        let e = blended(c, d.as_ref(), cmu.unwrap_or(0.0));
        for (i, r) in sihks_of(&e, unit.unwrap_or(p.time_unit(c)), p)
            .into_iter()
            .enumerate()
        {
            rows[c.vertices[i] as usize] = r;
        }
    }
    rows
}

fn key(p: [f64; 3]) -> [u64; 3] {
    p.map(f64::to_bits)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut files = Vec::new();
    let mut kind = Kind::Partial;
    let mut strengths = vec![2u8, 4];
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--kind" => kind = Kind::parse(it.next().unwrap()).unwrap(),
            "--strengths" => {
                strengths = it
                    .next()
                    .unwrap()
                    .split(',')
                    .map(|s| s.parse().unwrap())
                    .collect()
            }
            f => files.push(f.to_string()),
        }
    }
    let params = heatseek_index::IndexParams::default().descriptor;
    let sp = heatseek_spectral_params(&params);
    let k = params.spectrum.k;
    println!("file kind strength, then per blend: error in standardised units, mean/median over kept vertices");
    let blends: Vec<Option<f64>> = vec![None, Some(0.0), Some(3.0), Some(10.0), Some(30.0)];
    for f in &files {
        let src = heatseek_mesh::load(std::path::Path::new(f)).unwrap().0;
        let ws = surface(&src, &sp).unwrap().mesh.into_owned();
        let wsp = spectrum(&ws, &sp).unwrap();
        let wd = describe_blended(&ws, &wsp, &params.sihks, k, None, None);
        // The plain sums must be what `sihks` computes.
        let check = sihks(&wsp, &params.sihks);
        let worst = (0..ws.positions.len())
            .map(|v| {
                check
                    .row(v)
                    .iter()
                    .zip(&wd[v])
                    .map(|(a, b)| (*a as f64 - b).abs())
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        eprintln!("{f}: plain sums vs sihks: worst difference {worst:.2e}");
        let index: HashMap<[u64; 3], usize> = ws
            .positions
            .iter()
            .enumerate()
            .map(|(i, p)| (key(*p), i))
            .collect();
        // Per-bin standard deviation over the source's rows: errors in the words' units.
        let dim = params.sihks.bins;
        let sd: Vec<f64> = (0..dim)
            .map(|b| {
                let m = wd.iter().map(|r| r[b]).sum::<f64>() / wd.len() as f64;
                (wd.iter().map(|r| (r[b] - m).powi(2)).sum::<f64>() / wd.len() as f64).sqrt()
            })
            .collect();
        for &s in &strengths {
            let v = make(&src, kind, s, 7).unwrap();
            let vs = surface(&v, &sp).unwrap().mesh.into_owned();
            let nsp = spectrum(&vs, &sp).unwrap();
            let mut line = format!("{} {kind} {s}", f.rsplit('/').next().unwrap());
            let whole_area = wsp.components.iter().map(|c| c.area).sum::<f64>();
            let runs = blends
                .iter()
                .map(|&b| (b, None))
                .chain([(None, Some(whole_area))]);
            for (b, unit) in runs {
                let d = describe_blended(&vs, &nsp, &params.sihks, k, b, unit);
                let mut err = Vec::new();
                for (i, p) in vs.positions.iter().enumerate() {
                    let Some(&w) = index.get(&key(*p)) else {
                        continue;
                    };
                    let e: f64 = (0..dim)
                        .map(|j| ((d[i][j] - wd[w][j]) / sd[j]).powi(2))
                        .sum();
                    err.push(e.sqrt());
                }
                err.sort_by(|a, b| a.total_cmp(b));
                let mean = err.iter().sum::<f64>() / err.len().max(1) as f64;
                let name = match (b, unit) {
                    (_, Some(_)) => "N, the source's area as unit".to_string(),
                    (None, None) => "N".into(),
                    (Some(c), None) => format!("c{c}"),
                };
                line += &format!("  {name}: {mean:.3}/{:.3}", err[err.len() / 2]);
            }
            println!("{line}");
        }
    }
}

fn heatseek_spectral_params(
    p: &heatseek_descriptor::Params,
) -> heatseek_descriptor::SpectrumParams {
    // The variants here are clean: no fairing, so both sides see the same geometry.
    heatseek_descriptor::SpectrumParams {
        fairing: 0.0,
        ..p.spectrum.clone()
    }
}
