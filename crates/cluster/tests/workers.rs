//! The driver in one process with 1..4 timely workers (no network: timely's in-process
//! channels) builds the index `heatseek_ingest::ingest_files` builds, byte for byte, with
//! and without a descriptor cache; ingest errors come back as they would on one machine.
//! The multi-process runs (TCP, faults) are tested on the binary: crates/cli/tests/cluster.rs.

use std::path::Path;
use std::time::Duration;

use heatseek_cluster::{add_files, index_dir, read_hostfile, Cluster, ClusterError};
use heatseek_index::Index;
use heatseek_ingest::{
    file_entries, ingest_dir, ingest_files, scan_dir, IngestError, IngestOptions, IngestSummary,
};
use heatseek_mesh::io::{write, Format};
use heatseek_mesh::subdivide::icosphere;

/// Three classes of three bent ellipsoids (162 vertices each) and two broken files.
fn library(dir: &Path) {
    let classes = [
        ("round", (1.0, 1.0)),
        ("long", (3.0, 0.6)),
        ("flat", (2.0, 2.0)),
    ];
    for (c, (class, (a, b))) in classes.into_iter().enumerate() {
        std::fs::create_dir_all(dir.join(class)).unwrap();
        for i in 0..3 {
            let mut m = icosphere(2);
            for p in m.positions.iter_mut() {
                let x = p[0] * a;
                *p = [
                    x,
                    p[1] * b + 0.07 * i as f64 * x * x,
                    p[2] * (0.4 + 0.2 * c as f64),
                ];
            }
            let fmt = [Format::Obj, Format::Off, Format::Ply][i];
            write(
                &dir.join(class)
                    .join(format!("{class}-{i}.{}", fmt.extension())),
                &m,
                fmt,
            )
            .unwrap();
        }
    }
    std::fs::write(dir.join("round/broken.obj"), "v 0 0 0\nf 1 2 3\n").unwrap();
    std::fs::write(dir.join("long/empty.off"), "").unwrap();
}

fn cluster(workers: usize) -> Cluster {
    Cluster {
        hosts: vec!["127.0.0.1:0".into()],
        process: 0,
        workers,
        threads_per_worker: 1,
        connect_timeout: Duration::from_secs(10),
        stall_timeout: Duration::from_secs(60),
        report: false,
    }
}

fn opts(cache: Option<&Path>) -> IngestOptions {
    let mut o = IngestOptions {
        jobs: 1,
        cache_dir: cache.map(Path::to_path_buf),
        ..Default::default()
    };
    o.params.descriptor.spectrum.k = 20;
    o.params.sample_cap = 2000;
    o
}

fn clustered(root: &Path, o: &IngestOptions, workers: usize) -> (Vec<u8>, IngestSummary) {
    let mut got = None;
    let report = index_dir(
        root,
        o,
        &cluster(workers),
        &mut |index: &Index, s: &IngestSummary| {
            got = Some((index.to_bytes().map_err(|e| e.to_string())?, s.clone()));
            Ok(())
        },
    )
    .unwrap();
    assert_eq!(report.local.len(), workers);
    assert_eq!(report.local.iter().map(|w| w.files).sum::<usize>(), 11);
    assert_eq!(report.bytes_sent, 0, "one process: nothing on the network");
    got.expect("commit was called")
}

#[test]
fn any_number_of_workers_gives_the_ingest_index_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("lib");
    library(&root);
    let (want, summary) = ingest_dir(&root, &opts(None)).unwrap();
    let want = want.to_bytes().unwrap();
    assert_eq!(summary.indexed, 9);
    assert_eq!(summary.skipped.len(), 2);
    for workers in [1, 2, 3, 4] {
        let (got, s) = clustered(&root, &opts(None), workers);
        assert!(
            got == want,
            "{workers} worker(s), no cache: the index differs"
        );
        assert_eq!(s.skipped, summary.skipped);
        assert_eq!(s.indexed, 9);
        assert_eq!(s.sample_size, summary.sample_size);
    }
    // With a cache: first run computes, second takes every descriptor from it.
    let cache = dir.path().join("cache");
    let (got, s) = clustered(&root, &opts(Some(&cache)), 3);
    assert!(got == want, "3 workers, cold cache: the index differs");
    assert_eq!((s.computed, s.cache_hits), (9, 0));
    let (got, s) = clustered(&root, &opts(Some(&cache)), 2);
    assert!(got == want, "2 workers, warm cache: the index differs");
    assert_eq!((s.computed, s.cache_hits), (0, 9));
}

/// `heatseek add` across workers: the library of two classes, then the third class, a
/// broken file and a replacement of an indexed path added with ingest's `add_files` and
/// with the driver on 1..3 workers (cold and warm cache): the same library, byte for byte.
#[test]
fn add_across_workers_gives_the_ingest_add_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("lib");
    library(&root);
    let all = scan_dir(&root).unwrap();
    let (first, _): (Vec<_>, Vec<_>) = all.iter().cloned().partition(|f| !f.1.starts_with("flat/"));
    let (base, _) = ingest_files(&first, &opts(None)).unwrap();
    let mut added: Vec<std::path::PathBuf> = all
        .iter()
        .filter(|f| f.1.starts_with("flat/"))
        .map(|f| f.0.clone())
        .collect();
    added.push(root.join("round/broken.obj"));
    added.push(root.join("round/round-0.obj"));
    let entries = file_entries(&added, Some(&root), None);
    let mut o = opts(None);
    o.params = base.params.clone();
    let mut want = base.clone();
    let summary = heatseek_ingest::add_files(&mut want, &entries, &o).unwrap();
    assert_eq!(summary.indexed, 4, "3 new shapes and a replacement");
    assert_eq!(summary.skipped.len(), 1);
    let want = want.to_bytes().unwrap();
    let cache = dir.path().join("cache");
    for (workers, cache) in [(1, None), (2, None), (3, Some(&cache)), (2, Some(&cache))] {
        let mut o = opts(cache.map(|c| c.as_path()));
        // Only process 0's library counts: the parameters come from it.
        o.params.descriptor.spectrum.k = 7;
        let mut got = None;
        let report = add_files(
            Some(base.clone()),
            entries.clone(),
            &o,
            &cluster(workers),
            &mut |index: &Index, s: &IngestSummary| {
                got = Some((index.to_bytes().map_err(|e| e.to_string())?, s.clone()));
                Ok(())
            },
        )
        .unwrap();
        let (got, s) = got.expect("commit was called");
        assert!(
            got == want,
            "{workers} worker(s), cache {cache:?}: the library differs"
        );
        assert_eq!(s.indexed, 4);
        assert_eq!(s.skipped, summary.skipped);
        assert_eq!(s.window_source, "index");
        assert_eq!(report.local.iter().map(|w| w.files).sum::<usize>(), 5);
        if cache.is_some() && workers == 2 {
            assert_eq!((s.computed, s.cache_hits), (0, 4), "warm cache");
        }
    }
    // Process 0 must bring the library.
    let e = add_files(
        None,
        entries,
        &o,
        &cluster(1),
        &mut |_: &Index, _: &IngestSummary| panic!("nothing to commit"),
    )
    .unwrap_err();
    assert!(e.to_string().contains("needs the library"), "{e}");
}

#[test]
fn nothing_indexable_is_the_ingest_error() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("a.obj"), "v 0 0 0\n").unwrap();
    std::fs::write(dir.path().join("b.off"), "OFF\n1 0 0\n").unwrap();
    let e = index_dir(
        dir.path(),
        &opts(None),
        &cluster(2),
        &mut |_: &Index, _: &IngestSummary| panic!("nothing to commit"),
    )
    .unwrap_err();
    match e {
        ClusterError::Ingest(IngestError::NothingIndexed { skipped }) => {
            assert_eq!(skipped.len(), 2, "{skipped:?}")
        }
        e => panic!("unexpected {e}"),
    }
}

#[test]
fn a_failed_write_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("lib");
    library(&root);
    let e = index_dir(
        &root,
        &opts(None),
        &cluster(2),
        &mut |_: &Index, _: &IngestSummary| Err("disk full".into()),
    )
    .unwrap_err();
    assert!(e.to_string().contains("disk full"), "{e}");
}

#[test]
fn host_files_are_read_strictly() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("hosts");
    std::fs::write(
        &f,
        "# cluster\n10.0.0.1:2101\n\nnode-b:2101  # second\n[::1]:7000\n",
    )
    .unwrap();
    assert_eq!(
        read_hostfile(&f).unwrap(),
        ["10.0.0.1:2101", "node-b:2101", "[::1]:7000"]
    );
    for bad in [
        "",
        "# only a comment\n",
        "host\n",
        "host:port\n",
        "a b:1\n",
        ":80\n",
    ] {
        std::fs::write(&f, bad).unwrap();
        let e = read_hostfile(&f).unwrap_err().to_string();
        assert!(e.starts_with("host file "), "{bad:?}: {e}");
    }
    assert!(read_hostfile(&dir.path().join("missing")).is_err());
}
