//! The writer lock and the checked read-modify-write, within one process (threads stand in
//! for processes: flock locks belong to open files, so two opens exclude each other). The
//! process-level races are in crates/cli/tests/concurrent.rs.

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use heatseek_index::lock::{lock_path, utc, Holder, LibraryWriter, LockError, Wait, WriterLock};
use heatseek_index::{Index, IndexParams, ShapeRecord, Vocabulary};

fn index(n: usize) -> Index {
    let dim = 4;
    let samples: Vec<f32> = (0..200 * dim)
        .map(|i| ((i as u64 * 2654435761) % 1000) as f32 / 1000.0)
        .collect();
    let params = IndexParams {
        vocab_size: 4,
        ..Default::default()
    };
    let vocabulary = Vocabulary::train(&samples, dim, &vec![1.0; 200], 4, 3).unwrap();
    let shapes = (0..n)
        .map(|i| ShapeRecord {
            id: i as u32,
            path: format!("c/shape-{i:03}.obj"),
            class: "c".into(),
            vertices: 10,
            faces: 16,
            components: 1,
            bag: vocabulary
                .bag_rows(&samples[i * 10 * dim..(i + 1) * 10 * dim], &[1.0; 10])
                .unwrap(),
            parts: Vec::new(),
            local: None,
            band: (-18.0, -1.5),
            fits_window: true,
            content_hash: format!("{i:064x}"),
            views: Vec::new(),
            plane_views: Vec::new(),
            open_boundary: 0.0,
        })
        .collect();
    let mut idx = Index {
        params,
        vocabulary,
        local_vocabulary: None,
        shapes,
        skipped: Vec::new(),
        idf: Vec::new(),
    };
    idx.refresh_idf();
    idx
}

fn quiet(_: &Path, _: &Holder) {}

#[test]
fn a_held_lock_names_its_holder_and_is_empty_after_release() {
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib.hsx");
    assert_eq!(lock_path(&lib), dir.path().join("lib.hsx.lock"));
    let before = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs();
    let held = WriterLock::acquire(&lib, Wait::Fail).unwrap();
    let text = std::fs::read_to_string(lock_path(&lib)).unwrap();
    assert!(
        text.starts_with(&format!("pid {}\n", std::process::id())),
        "{text:?}"
    );
    match WriterLock::acquire(&lib, Wait::Fail) {
        Err(LockError::Held { library, holder }) => {
            assert_eq!(library, lib);
            assert_eq!(holder.pid, Some(std::process::id()));
            let since = holder.since.expect("start time");
            assert!(
                since >= before && since <= before + 60,
                "{since} vs {before}"
            );
            let msg = LockError::Held { library, holder }.to_string();
            assert!(
                msg.contains(&format!("pid {}", std::process::id())) && msg.contains(" UTC"),
                "{msg}"
            );
        }
        other => panic!("expected Held, got {other:?}"),
    }
    drop(held);
    assert_eq!(std::fs::read(lock_path(&lib)).unwrap(), b"");
    // Free again: taken at once.
    drop(WriterLock::acquire(&lib, Wait::Fail).unwrap());
}

#[test]
fn a_blocked_writer_is_told_once_and_proceeds_after_release() {
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib.hsx");
    let held = WriterLock::acquire(&lib, Wait::Fail).unwrap();
    let released = AtomicBool::new(false);
    let told = AtomicUsize::new(0);
    std::thread::scope(|s| {
        let t = s.spawn(|| {
            let notify = |l: &Path, h: &Holder| {
                assert_eq!(l, lib.as_path());
                assert_eq!(h.pid, Some(std::process::id()));
                told.fetch_add(1, Ordering::SeqCst);
            };
            let g = WriterLock::acquire(&lib, Wait::Block(&notify)).unwrap();
            assert!(
                released.load(Ordering::SeqCst),
                "got the lock before it was released"
            );
            drop(g);
        });
        // The waiter must be told while the lock is still held.
        let t0 = Instant::now();
        while told.load(Ordering::SeqCst) == 0 {
            assert!(t0.elapsed() < Duration::from_secs(10), "never told");
            std::thread::sleep(Duration::from_millis(5));
        }
        std::thread::sleep(Duration::from_millis(100));
        released.store(true, Ordering::SeqCst);
        drop(held);
        t.join().unwrap();
    });
    assert_eq!(told.load(Ordering::SeqCst), 1);
}

#[test]
fn writers_in_threads_never_lose_an_update() {
    // Each of 8 threads adds its own shapes through open → change → commit.
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib.hsx");
    let base = index(0);
    base.save(&lib).unwrap();
    let all = index(16);
    std::thread::scope(|s| {
        for t in 0..8 {
            let (lib, all) = (&lib, &all);
            s.spawn(move || {
                for k in 0..2 {
                    let (w, mut idx) = LibraryWriter::open(lib, Wait::Block(&quiet)).unwrap();
                    idx.shapes.push(all.shapes[t * 2 + k].clone());
                    idx.shapes.sort_by(|a, b| a.path.cmp(&b.path));
                    idx.refresh_idf();
                    w.commit(&idx).unwrap();
                }
            });
        }
    });
    assert_eq!(Index::open(&lib).unwrap(), all);
}

#[test]
fn commit_refuses_when_the_file_changed_underneath() {
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("lib.hsx");
    index(3).save(&lib).unwrap();
    let (w, mut idx) = LibraryWriter::open(&lib, Wait::Fail).unwrap();
    idx.shapes.pop();
    // A writer that does not take the lock replaces the file meanwhile.
    let foreign = index(5);
    foreign.save(&lib).unwrap();
    let err = w.commit(&idx).unwrap_err();
    assert!(matches!(err, LockError::Changed { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(
        msg.contains("lib.hsx") && msg.contains("without taking the lock"),
        "{msg}"
    );
    assert_eq!(Index::open(&lib).unwrap(), foreign, "nothing was written");
    // The lock was released with the refused writer.
    drop(WriterLock::acquire(&lib, Wait::Fail).unwrap());

    // The same file rewritten with the same bytes is not a change.
    let (w, idx) = LibraryWriter::open(&lib, Wait::Fail).unwrap();
    foreign.save(&lib).unwrap();
    w.commit(&idx).unwrap();
}

#[test]
fn create_refuses_a_file_that_appeared_and_replaces_one_that_did_not_change() {
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("new.hsx");
    let w = LibraryWriter::create(&lib, Wait::Fail).unwrap();
    index(2).save(&lib).unwrap();
    let err = w.commit(&index(4)).unwrap_err();
    assert!(err.to_string().contains("read no file, now "), "{err}");
    assert_eq!(Index::open(&lib).unwrap(), index(2));

    // Replacing an existing (even unreadable) file that nobody touched works.
    std::fs::write(&lib, b"not an index").unwrap();
    let w = LibraryWriter::create(&lib, Wait::Fail).unwrap();
    w.commit(&index(4)).unwrap();
    assert_eq!(Index::open(&lib).unwrap(), index(4));
}

#[test]
fn opening_a_missing_library_fails_without_a_lock_file() {
    let dir = tempfile::tempdir().unwrap();
    let lib = dir.path().join("typo.hsx");
    let err = LibraryWriter::open(&lib, Wait::Fail).unwrap_err();
    assert!(err.to_string().contains("typo.hsx"), "{err}");
    assert!(!lock_path(&lib).exists());
    // A lock in a folder that does not exist names the lock file.
    let err = WriterLock::acquire(&dir.path().join("no/such.hsx"), Wait::Fail).unwrap_err();
    assert!(err.to_string().contains("such.hsx.lock"), "{err}");
}

#[test]
fn utc_formats_known_instants() {
    assert_eq!(utc(0), "1970-01-01 00:00:00 UTC");
    assert_eq!(utc(1_700_000_000), "2023-11-14 22:13:20 UTC");
    assert_eq!(utc(951_782_400), "2000-02-29 00:00:00 UTC");
    assert_eq!(utc(4_102_444_799), "2099-12-31 23:59:59 UTC");
}
