//! `heatseek index` without the CLI crate (so benchmarks only need mesh..ingest to build):
//!
//!     ingest DIR OUT.hsx [--jobs N] [--cache DIR] [--views N]
//!
//! `--views 0` describes each shape once (no partial views), like the reference pipeline.
//!
//! Prints `{"shapes": n, "summary": IngestSummary}` as JSON, like `heatseek index --json`.
use heatseek_ingest::{ingest_dir, IngestOptions};
use std::path::PathBuf;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let mut opts = IngestOptions::default();
    let mut i = 2;
    while i < a.len() {
        match a[i].as_str() {
            "--jobs" => opts.jobs = a[i + 1].parse().expect("--jobs N"),
            "--cache" => opts.cache_dir = Some(PathBuf::from(&a[i + 1])),
            "--views" => opts.params.views.count = a[i + 1].parse().expect("--views N"),
            x => panic!("unknown argument {x}"),
        }
        i += 2;
    }
    let (index, summary) = ingest_dir(a[0].as_ref(), &opts).expect("ingest");
    index.save(a[1].as_ref()).expect("save");
    let v = serde_json::json!({"shapes": index.shapes.len(), "summary": summary});
    println!("{v}");
}
