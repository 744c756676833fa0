//! Mesh load throughput (MB/s) over the 31 shared pose meshes.
//!
//! ```text
//! cargo bench --bench load                 # median of 5 passes
//! cargo bench --bench load -- --repeat 11
//! ```
//! The files are read into memory first, so the numbers are parse + validate + repair,
//! not disk. Rows: `load` (the full `heatseek_mesh::load_bytes`: read, validate, repair,
//! facts) and `read` (reader only, `io::read_raw`) for the OBJ files as shipped, then the
//! same meshes converted in memory to OFF, PLY (ASCII and binary) and binary STL, to
//! compare the readers. MB/s is over each format's own byte size. One thread.

use std::time::Instant;

use heatseek_mesh::io::{self, Format, PlyExtras};
use heatseek_mesh::{load_bytes, TriMesh};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() {
    let mut repeat = 5usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--repeat" => {
                repeat = args
                    .next()
                    .and_then(|x| x.parse().ok())
                    .expect("--repeat N")
            }
            "--bench" => {}
            other => panic!("unknown flag {other}"),
        }
    }
    let files = heatseek_suite::shared_or_exit().poses();
    let obj: Vec<Vec<u8>> = files.iter().map(|p| std::fs::read(p).unwrap()).collect();
    let meshes: Vec<TriMesh> = obj
        .iter()
        .map(|d| {
            load_bytes(d, Format::Obj)
                .unwrap_or_else(|e| panic!("{e}"))
                .0
        })
        .collect();
    let convert = |f: &dyn Fn(&TriMesh, &mut Vec<u8>)| -> Vec<Vec<u8>> {
        meshes
            .iter()
            .map(|m| {
                let mut b = Vec::new();
                f(m, &mut b);
                b
            })
            .collect()
    };
    let sets: Vec<(&str, Format, Vec<Vec<u8>>)> = vec![
        ("obj (shipped)", Format::Obj, obj.clone()),
        (
            "off",
            Format::Off,
            convert(&|m, b| io::write_to(b, m, Format::Off).unwrap()),
        ),
        (
            "ply ascii",
            Format::Ply,
            convert(&|m, b| io::write_ply_to(b, m, &PlyExtras::default(), false).unwrap()),
        ),
        (
            "ply binary le",
            Format::Ply,
            convert(&|m, b| io::write_ply_to(b, m, &PlyExtras::default(), true).unwrap()),
        ),
        (
            "stl binary",
            Format::Stl,
            convert(&|m, b| io::write_to(b, m, Format::Stl).unwrap()),
        ),
    ];
    let faces: usize = meshes.iter().map(|m| m.face_count()).sum();
    println!(
        "load throughput over {} shared meshes ({} faces in all), median of {repeat} passes",
        files.len(),
        faces
    );
    println!(
        "{:<16} {:<6} {:>9} {:>10} {:>9} {:>12}",
        "format", "stage", "MB", "ms/pass", "MB/s", "Mfaces/s"
    );
    for (name, format, data) in &sets {
        let mb: f64 = data.iter().map(|d| d.len()).sum::<usize>() as f64 / 1e6;
        for stage in ["load", "read"] {
            let mut times = Vec::new();
            for _ in 0..repeat {
                let t = Instant::now();
                let mut check = 0usize;
                for d in data {
                    check += if stage == "load" {
                        load_bytes(d, *format).unwrap().0.face_count()
                    } else {
                        io::read_raw(d, *format).unwrap().mesh.face_count()
                    };
                }
                times.push(t.elapsed().as_secs_f64());
                assert_eq!(check, faces, "{name}");
            }
            let s = median(times);
            println!(
                "{:<16} {:<6} {:>9.2} {:>10.1} {:>9.1} {:>12.2}",
                name,
                stage,
                mb,
                s * 1e3,
                mb / s,
                faces as f64 / s / 1e6
            );
        }
    }
}
