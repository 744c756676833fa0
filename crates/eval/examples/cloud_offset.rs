//! Where does a point cloud's bag part from its mesh's? Diagnostics for issue 13.
//!
//! cargo run --release -p heatseek-eval --example cloud_offset -- POSES_DIR CLASS/FILE [N...]
//!
//! Environment: `KS=10,15,30` neighbour counts to compare; `NK`, `TILT` (degrees), `OFFSET`
//! (spacings) for `heatseek_spectral::cloud::CloudOptions`; `CONTACT=1` only counts the
//! mesh's self-contacts (vertices within ½ / 1 / 2 / 4 mean edge lengths of surface more
//! than 30 edges away). The index of /work/shared poses is kept in
//! /tmp/heatseek-cloud-offset-index.hsx between runs.
//!
//! Indexes POSES_DIR (default parameters), samples clouds of N points from CLASS/FILE and
//! prints, for the mesh (cotan, robust) and each cloud: λᵢ/λ₁, the per-point SI-HKS error at
//! the nearest mesh vertex, the mass weights, and bag distances to the mesh's stored bag
//! with one ingredient swapped at a time (eigenvalues, mass).
use std::path::PathBuf;

use heatseek_descriptor::{sihks, spectrum, Descriptors, ShapeSpectrum};
use heatseek_ingest::{ingest_dir, IngestOptions};
use heatseek_mesh::sample::sample_surface;
use heatseek_mesh::{load, PointCloud, TriMesh};
use heatseek_spectral::LaplacianKind;

fn ratios(s: &ShapeSpectrum) -> Vec<f64> {
    let c = s
        .components
        .iter()
        .max_by_key(|c| c.vertices.len())
        .unwrap();
    let v = c.clamped_values();
    let l1 = c.first_nonzero().unwrap();
    v.iter().map(|x| x / l1).collect()
}

fn nearest(mesh: &TriMesh, p: [f64; 3]) -> usize {
    let mut best = (f64::INFINITY, 0);
    for (i, q) in mesh.positions.iter().enumerate() {
        let d = (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>();
        if d < best.0 {
            best = (d, i);
        }
    }
    best.1
}

/// Mean ‖a_i − b_map(i)‖ / mean ‖b_map(i)‖.
fn rel_err(a: &Descriptors, b: &Descriptors, map: &[usize]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (i, &j) in map.iter().enumerate() {
        let (x, y) = (a.row(i), b.row(j));
        num += x
            .iter()
            .zip(y)
            .map(|(p, q)| ((p - q) as f64).powi(2))
            .sum::<f64>()
            .sqrt();
        den += y.iter().map(|q| (*q as f64).powi(2)).sum::<f64>().sqrt();
    }
    num / den
}

fn bin_means(d: &Descriptors) -> Vec<f64> {
    let mut m = vec![0.0; d.dim];
    let mut w = 0.0;
    for i in 0..d.len() {
        if !d.valid.is_empty() && !d.valid[i] {
            continue;
        }
        let a = d.vertex_area[i];
        w += a;
        for (k, x) in d.row(i).iter().enumerate() {
            m[k] += a * *x as f64;
        }
    }
    m.iter().map(|x| x / w).collect()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let root = PathBuf::from(&args[0]);
    let file = &args[1];
    let sizes: Vec<usize> = if args.len() > 2 {
        args[2..].iter().map(|s| s.parse().unwrap()).collect()
    } else {
        vec![3000, 6000, 12000, 24000]
    };
    let opts = IngestOptions {
        quiet: true,
        cache_dir: Some(PathBuf::from("/tmp/heatseek-cloud-retrieval-cache")),
        ..Default::default()
    };
    if std::env::var("CONTACT").is_ok() {
        let (mesh, _) = load(&root.join(file)).unwrap();
        contacts(&mesh);
        return;
    }
    let saved = PathBuf::from("/tmp/heatseek-cloud-offset-index.hsx");
    let index = if saved.exists() && root.ends_with("poses") && root.starts_with("/work/shared") {
        heatseek_index::Index::open(&saved).unwrap()
    } else {
        let (index, _) = ingest_dir(&root, &opts).unwrap();
        if root.starts_with("/work/shared") {
            index.save(&saved).unwrap();
        }
        index
    };
    let params = index.params.descriptor.clone();
    let d = |a: &[f32], b: &[f32]| index.params.distance.eval(a, b, &index.idf);
    let rec = index.shape_by_path(file).unwrap();
    let (mesh, _) = load(&root.join(file)).unwrap();
    println!(
        "{file}: {} vertices, area {:.5}",
        mesh.vertex_count(),
        mesh.total_area()
    );
    if std::env::var("CONTACT").is_ok() {
        contacts(&mesh);
        return;
    }
    let s_mesh = spectrum(&mesh, &params.spectrum).unwrap();
    let mut rp = params.spectrum.clone();
    rp.laplacian = LaplacianKind::Robust;
    let s_rob = spectrum(&mesh, &rp).unwrap();
    let d_mesh = sihks(&s_mesh, &params.sihks);
    let bag_mesh = index.vocabulary.bag(&d_mesh).unwrap();
    println!("stored bag vs recomputed: {:.4}", d(&bag_mesh, &rec.bag));
    let d_rob = sihks(&s_rob, &params.sihks);
    println!(
        "robust mesh bag vs cotan mesh bag: {:.4}",
        d(&index.vocabulary.bag(&d_rob).unwrap(), &rec.bag)
    );
    let idx = [2usize, 3, 5, 10, 20, 40, 60, 80, 99];
    let show = |name: &str, s: &ShapeSpectrum| {
        let r = ratios(s);
        let base = ratios(&s_mesh);
        println!(
            "{name:>22} λ1={:.3} k={} λi/λ1 rel. to cotan mesh: {}",
            s.components[0].first_nonzero().unwrap(),
            r.len(),
            idx.iter()
                .filter(|&&i| i < r.len() && i < base.len())
                .map(|&i| format!("{i}:{:+.1}%", 100.0 * (r[i] / base[i] - 1.0)))
                .collect::<Vec<_>>()
                .join(" ")
        );
    };
    show("robust mesh", &s_rob);
    println!("bin means, cotan mesh: {:?}", fmt(&bin_means(&d_mesh)));
    // The mesh's own vertices as a cloud.
    let verts = PointCloud {
        positions: mesh.positions.clone(),
    };
    let mut clouds: Vec<(String, PointCloud)> = vec![("mesh vertices".into(), verts)];
    for &n in &sizes {
        clouds.push((
            format!("{n}-point cloud"),
            sample_surface(&mesh, n, 7).unwrap(),
        ));
    }
    let mut bags = Vec::new();
    for (name, c) in &clouds {
        let s = spectrum(c, &params.spectrum).unwrap();
        show(name, &s);
        let dc = sihks(&s, &params.sihks);
        let map: Vec<usize> = c.positions.iter().map(|&p| nearest(&mesh, p)).collect();
        let e = rel_err(&dc, &d_mesh, &map);
        let (bad, total, _) = shortcuts(&mesh, &c.positions, &map, 4.0);
        println!(
            "{name:>22}: {bad} of {total} union edges are shortcuts (geodesic > 4 × straight)"
        );
        let bag = index.vocabulary.bag(&dc).unwrap();
        // Mesh descriptors at the nearest vertex, weighted by the cloud's point mass.
        let mut moved = d_mesh.clone();
        moved.values = map.iter().flat_map(|&j| d_mesh.row(j).to_vec()).collect();
        moved.vertex_area = dc.vertex_area.clone();
        moved.component = vec![0; map.len()];
        moved.valid = dc.valid.clone();
        let bag_mesh_desc = index.vocabulary.bag(&moved).unwrap();
        // Cloud descriptors with uniform mass.
        let mut uni = dc.clone();
        uni.vertex_area.iter_mut().for_each(|a| *a = 1.0);
        let bag_uni = index.vocabulary.bag(&uni).unwrap();
        // Cloud eigenvectors with the mesh's eigenvalues λᵢ (scaled to the cloud's λ₁).
        let mut swapped = s.clone();
        {
            let c0 = swapped
                .components
                .iter_mut()
                .max_by_key(|c| c.vertices.len())
                .unwrap();
            let l1 = c0.first_nonzero().unwrap();
            let rm = ratios(&s_mesh);
            let k = c0.values.len().min(rm.len());
            for (v, r) in c0.values.iter_mut().zip(&rm) {
                if *v > 0.0 {
                    *v = r * l1;
                }
            }
            c0.values.truncate(k);
            let nv = c0.vertices.len();
            c0.vectors.truncate(nv * k);
        }
        let bag_sw = index
            .vocabulary
            .bag(&sihks(&swapped, &params.sihks))
            .unwrap();
        let masses: Vec<f64> = dc.vertex_area.clone();
        let mean = masses.iter().sum::<f64>() / masses.len() as f64;
        let cv = (masses.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / masses.len() as f64)
            .sqrt()
            / mean;
        println!(
            "{name:>22}: parts {}, area {:.5}, mass CV {:.2}, SI-HKS rel. err at nearest vertex {:.3}; \
             bag to mesh {:.4} | mesh desc.+cloud mass {:.4} | cloud desc. uniform mass {:.4} | \
             mesh λ ratios {:.4}",
            s.components.len(),
            masses.iter().sum::<f64>(),
            cv,
            e,
            d(&bag, &rec.bag),
            d(&bag_mesh_desc, &rec.bag),
            d(&bag_uni, &rec.bag),
            d(&bag_sw, &rec.bag),
        );
        println!("{:>22}  bin means: {:?}", "", fmt(&bin_means(&dc)));
        bags.push(bag);
    }
    // Variants: neighbour count k, blue-noise sampling.
    let n0 = sizes[0];
    let base = sample_surface(&mesh, n0, 7).unwrap();
    let ks: Vec<usize> = std::env::var("KS")
        .unwrap_or("10,15,20,30,50".into())
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    for &k in &ks {
        let s = cloud_spectrum(&base.positions, k, params.spectrum.k);
        let dc = sihks(&s, &params.sihks);
        let bag = index.vocabulary.bag(&dc).unwrap();
        show(&format!("k={k}"), &s);
        println!(
            "{:>22}: bag to mesh {:.4}",
            format!("{n0} pts, k={k}"),
            d(&bag, &rec.bag)
        );
    }
    let blue = blue_noise(
        &sample_surface(&mesh, 6 * n0, 7).unwrap().positions,
        n0,
        mesh.total_area(),
    );
    let s = spectrum(&blue, &params.spectrum).unwrap();
    show(&format!("blue {}", blue.len()), &s);
    let bag = index.vocabulary.bag(&sihks(&s, &params.sihks)).unwrap();
    println!(
        "{:>22}: bag to mesh {:.4}",
        format!("blue-noise {}", blue.len()),
        d(&bag, &rec.bag)
    );
    for w in 1..bags.len().saturating_sub(1) {
        println!(
            "bag {} vs {}: {:.4}",
            clouds[w].0,
            clouds[w + 1].0,
            d(&bags[w], &bags[w + 1])
        );
    }
}

fn fmt(v: &[f64]) -> Vec<String> {
    v.iter().map(|x| format!("{x:.4}")).collect()
}

/// Union edges of a cloud whose endpoints (mapped to their nearest mesh vertices) are
/// farther apart on the mesh (Dijkstra over mesh edges) than `ratio` × their straight
/// distance: shortcuts between parts of the surface that only come close in space.
pub fn shortcuts(
    mesh: &TriMesh,
    cloud: &[[f64; 3]],
    map: &[usize],
    ratio: f64,
) -> (usize, usize, f64) {
    use std::collections::{BinaryHeap, HashMap, HashSet};
    let n = mesh.vertex_count();
    let mut adj: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
    for f in &mesh.faces {
        for k in 0..3 {
            let (a, b) = (f[k] as usize, f[(k + 1) % 3] as usize);
            let d = heatseek_mesh::norm(heatseek_mesh::sub(mesh.positions[a], mesh.positions[b]));
            adj[a].push((b, d));
            adj[b].push((a, d));
        }
    }
    let union = heatseek_spectral::cloud::union_mesh(cloud, heatseek_mesh::cloud::CLOUD_NEIGHBOURS);
    let mut edges: HashSet<(usize, usize)> = HashSet::new();
    for f in &union.faces {
        for k in 0..3 {
            let (a, b) = (f[k] as usize, f[(k + 1) % 3] as usize);
            edges.insert((a.min(b), a.max(b)));
        }
    }
    let h = adj.iter().flatten().map(|x| x.1).sum::<f64>()
        / adj.iter().map(|a| a.len()).sum::<usize>() as f64;
    let mut by_src: HashMap<usize, Vec<(usize, f64)>> = HashMap::new();
    for &(a, b) in &edges {
        let e = heatseek_mesh::norm(heatseek_mesh::sub(cloud[a], cloud[b]));
        by_src.entry(map[a]).or_default().push((map[b], e));
    }
    let mut bad = 0;
    let mut bad_len = 0.0;
    #[derive(PartialEq)]
    struct Item(f64, usize);
    impl Eq for Item {}
    impl PartialOrd for Item {
        fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
            Some(self.cmp(o))
        }
    }
    impl Ord for Item {
        fn cmp(&self, o: &Self) -> std::cmp::Ordering {
            o.0.total_cmp(&self.0)
        }
    }
    let mut dist: HashMap<usize, f64> = HashMap::new();
    for (&src, targets) in &by_src {
        let cut = targets.iter().map(|t| t.1).fold(0.0, f64::max) * ratio + 2.0 * h;
        dist.clear();
        let mut heap = BinaryHeap::new();
        dist.insert(src, 0.0);
        heap.push(Item(0.0, src));
        while let Some(Item(d, v)) = heap.pop() {
            if d > cut || d > *dist.get(&v).unwrap_or(&f64::INFINITY) {
                continue;
            }
            for &(w, l) in &adj[v] {
                let nd = d + l;
                if nd < *dist.get(&w).unwrap_or(&f64::INFINITY) && nd <= cut {
                    dist.insert(w, nd);
                    heap.push(Item(nd, w));
                }
            }
        }
        for &(t, e) in targets {
            let g = *dist.get(&t).unwrap_or(&f64::INFINITY);
            if g > ratio * e + 2.0 * h {
                bad += 1;
                bad_len += e;
            }
        }
    }
    (bad, edges.len(), bad_len)
}

/// Dart throwing over `cand` (in their random order) with the radius that keeps about `n`.
fn blue_noise(cand: &[[f64; 3]], n: usize, area: f64) -> PointCloud {
    use std::collections::HashMap;
    // Maximal Poisson-disk packing density ≈ 0.7·(2/√3)/r²... pick r by bisection on the count.
    let run = |r: f64| {
        let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
        let mut out: Vec<[f64; 3]> = Vec::new();
        let key = |p: [f64; 3]| p.map(|x| (x / r).floor() as i64);
        'next: for &p in cand {
            let k = key(p);
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        if let Some(v) = grid.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) {
                            for &j in v {
                                let q: [f64; 3] = out[j];
                                if (0..3).map(|a| (p[a] - q[a]).powi(2)).sum::<f64>() < r * r {
                                    continue 'next;
                                }
                            }
                        }
                    }
                }
            }
            grid.entry(k).or_default().push(out.len());
            out.push(p);
        }
        out
    };
    let (mut lo, mut hi) = (
        0.1 * (area / n as f64).sqrt(),
        3.0 * (area / n as f64).sqrt(),
    );
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        if run(mid).len() > n {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    PointCloud { positions: run(hi) }
}

fn cloud_spectrum(points: &[[f64; 3]], k: usize, pairs: usize) -> ShapeSpectrum {
    let env = |n: &str| std::env::var(n).ok().map(|v| v.parse::<f64>().unwrap());
    let o = heatseek_spectral::cloud::CloudOptions {
        k,
        normal_k: env("NK").map_or(k, |x| x as usize),
        max_tilt: env("TILT").map(|d| d.to_radians()),
        max_offset: env("OFFSET"),
    };
    let lap = heatseek_spectral::cloud::cloud_laplacian_with(points, &o);
    let e = heatseek_spectral::eigs(&lap, pairs, &Default::default()).unwrap();
    let n = points.len();
    let kk = e.values.len();
    let mut vectors = Vec::with_capacity(n * kk);
    for j in 0..kk {
        vectors.extend_from_slice(e.vectors.col_as_slice(j));
    }
    heatseek_descriptor::spectrum_from_eigenpairs(e.values.clone(), vectors, lap.mass.clone())
}

/// Vertices within 0.5 / 1 / 2 × the mean edge length of a vertex more than 30 edges away
/// on the mesh: places where two parts of the surface touch (or cross) without sharing
/// edges, which a point cloud cannot tell from one piece of surface.
pub fn contacts(mesh: &TriMesh) -> Vec<usize> {
    use std::collections::{HashMap, VecDeque};
    let n = mesh.vertex_count();
    let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut tot = 0.0;
    let mut cnt = 0usize;
    for f in &mesh.faces {
        for k in 0..3 {
            let (a, b) = (f[k] as usize, f[(k + 1) % 3] as usize);
            adj[a].push(b);
            adj[b].push(a);
            tot += heatseek_mesh::norm(heatseek_mesh::sub(mesh.positions[a], mesh.positions[b]));
            cnt += 1;
        }
    }
    let h = tot / cnt as f64;
    let r = 4.0 * h;
    let key = |p: [f64; 3]| p.map(|x| (x / r).floor() as i64);
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (i, &p) in mesh.positions.iter().enumerate() {
        grid.entry(key(p)).or_default().push(i);
    }
    // Per vertex: the distance to the nearest vertex more than 30 edges away (within r).
    let mut stamp = vec![usize::MAX; n];
    let mut near = vec![f64::INFINITY; n];
    for v in 0..n {
        let p = mesh.positions[v];
        let k = key(p);
        let mut close = Vec::new();
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    for &w in grid
                        .get(&[k[0] + dx, k[1] + dy, k[2] + dz])
                        .into_iter()
                        .flatten()
                    {
                        let d = heatseek_mesh::norm(heatseek_mesh::sub(p, mesh.positions[w]));
                        if w != v && d < r {
                            close.push((w, d));
                        }
                    }
                }
            }
        }
        if close.is_empty() {
            continue;
        }
        stamp[v] = v;
        let mut q = VecDeque::from([(v, 0)]);
        while let Some((u, d)) = q.pop_front() {
            if d == 30 {
                continue;
            }
            for &w in &adj[u] {
                if stamp[w] != v {
                    stamp[w] = v;
                    q.push_back((w, d + 1));
                }
            }
        }
        for (w, d) in close {
            if stamp[w] != v {
                near[v] = near[v].min(d);
            }
        }
    }
    let counts: Vec<usize> = [0.5, 1.0, 2.0, 4.0]
        .iter()
        .map(|f| near.iter().filter(|&&d| d < f * h).count())
        .collect();
    println!(
        "contact: {} / {} / {} / {} vertices within 0.5 / 1 / 2 / 4 mean edges ({h:.5}) of a vertex > 30 edges away",
        counts[0], counts[1], counts[2], counts[3]
    );
    counts
}
