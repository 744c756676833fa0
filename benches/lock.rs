//! What the writer lock costs `heatseek add` (issue 19): the lock taken and released on its
//! own; the whole locked read-modify-write (`LibraryWriter::open` + `commit`: lock, read,
//! re-read + CRC before the rename, save) against the plain one (`Index::open` + `save`),
//! interleaved, on a small and a large library; and, for scale, one `add` of a new
//! 2562-vertex mesh (load, eigensolve, SI-HKS, bag), which is what the lock sits around.
//!
//! Run: `cargo bench --bench lock` (HEATSEEK_BENCH_REPEATS=30 by default; medians).
//! Generated meshes only (icospheres); the library is in a temp folder (same disk as
//! /tmp), so the numbers include fsync.

use std::path::Path;
use std::time::Instant;

use heatseek_index::lock::{LibraryWriter, Wait, WriterLock};
use heatseek_index::Index;
use heatseek_ingest::{add_files, ingest_dir, IngestOptions};
use heatseek_mesh::io::{write, Format};
use heatseek_mesh::subdivide::icosphere;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn ellipsoid(path: &Path, level: u32, i: usize) {
    let mut m = icosphere(level);
    let a = 1.0 + 0.15 * i as f64;
    for q in m.positions.iter_mut() {
        *q = [q[0] * a, q[1] / a, q[2] * 0.8];
    }
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    write(path, &m, Format::Obj).unwrap();
}

/// Milliseconds of `f`.
fn ms(f: impl FnOnce()) -> f64 {
    let t = Instant::now();
    f();
    t.elapsed().as_secs_f64() * 1e3
}

fn main() {
    let repeats: usize = std::env::var("HEATSEEK_BENCH_REPEATS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(30);
    let dir = tempfile::tempdir().unwrap();
    let coll = dir.path().join("coll");
    for i in 0..6 {
        ellipsoid(&coll.join(format!("c{}/s{i}.obj", i % 2)), 3, i);
    }
    let opts = IngestOptions {
        jobs: 1,
        ..Default::default()
    };
    let (small, _) = ingest_dir(&coll, &opts).expect("ingest");
    // A large library: the small one's records repeated under new paths and ids.
    let mut large = small.clone();
    large.shapes = (0..100_000)
        .map(|i| {
            let mut s = small.shapes[i % small.shapes.len()].clone();
            s.id = i as u32;
            s.path = format!("big/{i:06}.obj");
            s
        })
        .collect();
    large.refresh_idf();

    let lib = dir.path().join("lib.hsx");
    let lock_ms: Vec<f64> = (0..repeats * 10)
        .map(|_| ms(|| drop(WriterLock::acquire(&lib, Wait::Fail).unwrap())))
        .collect();
    println!(
        "lock acquire + release alone (uncontended): median {:.3} ms over {} runs",
        median(lock_ms),
        repeats * 10
    );

    println!("\n| library | file | plain open + save | locked open + commit | difference |");
    println!("|---|---:|---:|---:|---:|");
    for (name, index, reps) in [
        ("6 shapes", &small, repeats),
        ("100k shapes", &large, repeats.div_ceil(3)),
    ] {
        index.save(&lib).unwrap();
        let bytes = std::fs::metadata(&lib).unwrap().len();
        let (mut plain, mut locked) = (Vec::new(), Vec::new());
        let plain_rmw = || {
            let i = Index::open(&lib).unwrap();
            i.save(&lib).unwrap();
        };
        let locked_rmw = || {
            let (w, i) = LibraryWriter::open(&lib, Wait::Fail).unwrap();
            w.commit(&i).unwrap();
        };
        // Interleaved, alternating which goes first, so drift and caching hit both alike.
        for r in 0..reps {
            if r % 2 == 0 {
                plain.push(ms(plain_rmw));
                locked.push(ms(locked_rmw));
            } else {
                locked.push(ms(locked_rmw));
                plain.push(ms(plain_rmw));
            }
        }
        let (p, l) = (median(plain), median(locked));
        println!(
            "| {name} | {:.0} kB | {p:.2} ms | {l:.2} ms | {:+.2} ms ({:+.1}%) |",
            bytes as f64 / 1e3,
            l - p,
            (l - p) / p * 100.0
        );
    }

    // For scale: one add of a new 2562-vertex mesh to the small library (no cache, so the
    // eigensolve runs, as for any new file), one thread.
    small.save(&lib).unwrap();
    let new = dir.path().join("new/egg/e.obj");
    ellipsoid(&new, 4, 9);
    let files = vec![(new.clone(), "egg/e.obj".to_string(), "egg".to_string())];
    let add: Vec<f64> = (0..repeats.div_ceil(3))
        .map(|_| {
            ms(|| {
                let (w, mut i) = LibraryWriter::open(&lib, Wait::Fail).unwrap();
                add_files(&mut i, &files, &opts).unwrap();
                w.commit(&i).unwrap();
            })
        })
        .collect();
    println!(
        "\none locked add of a 2562-vertex mesh (describe + bag + save), 1 thread: median {:.1} ms",
        median(add)
    );
}
