//! Several `heatseek` writers on one library at once (issue 19): concurrent adds lose
//! nothing, add/remove/index serialise, a killed writer leaves the old library and no stale
//! lock, `--no-wait` names the holder, readers never wait, a file changed behind a
//! writer's back is not overwritten, and a shared descriptor cache stays valid.
//!
//! Small generated ellipsoids keep it fast. Where a test needs a writer to hold the lock
//! for a while it sets the hidden test hook `HEATSEEK_TEST_HOLD_LOCK_MS` (the writer sleeps
//! that long, holding the lock, before its check and rename) and waits until the lock file
//! names the child's pid, so nothing depends on guessed start-up times.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use heatseek_index::lock::{lock_path, TEST_HOLD_ENV};
use heatseek_index::Index;
use heatseek_mesh::io::{write, Format};
use heatseek_mesh::subdivide::icosphere;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_heatseek"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("run heatseek")
}

/// Starts a writer in the background; `hold_ms` sets the test hook.
fn spawn(args: &[&str], hold_ms: Option<u64>) -> Child {
    let mut c = bin();
    c.args(args).stdout(Stdio::piped()).stderr(Stdio::piped());
    if let Some(ms) = hold_ms {
        c.env(TEST_HOLD_ENV, ms.to_string());
    }
    c.spawn().expect("spawn heatseek")
}

fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn p(x: &Path) -> &str {
    x.to_str().unwrap()
}

/// Waits until `child` holds the lock on `lib` (its pid is in the lock file).
fn wait_until_holding(child: &mut Child, lib: &Path) {
    let want = format!("pid {}\n", child.id());
    let t0 = Instant::now();
    loop {
        if std::fs::read_to_string(lock_path(lib)).is_ok_and(|t| t.starts_with(&want)) {
            return;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!("writer exited ({status}) before it was seen holding the lock");
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "writer never took the lock"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Writes an ellipsoid (axes from `i`, so every file differs) as `root/rel`.
fn mesh(root: &Path, rel: &str, i: usize) -> PathBuf {
    let f = root.join(rel);
    std::fs::create_dir_all(f.parent().unwrap()).unwrap();
    let (a, b) = (1.0 + 0.13 * i as f64, 1.0 / (1.0 + 0.07 * i as f64));
    let mut m = icosphere(2);
    for q in m.positions.iter_mut() {
        *q = [q[0] * a, q[1] * b, q[2] * 0.8];
    }
    write(&f, &m, Format::Obj).unwrap();
    f
}

/// A base collection (2 classes x 2) indexed into `dir/lib.hsx`.
fn base_library(dir: &Path) -> PathBuf {
    let base = dir.join("base");
    for (k, rel) in ["round/r0.obj", "round/r1.obj", "long/l0.obj", "long/l1.obj"]
        .iter()
        .enumerate()
    {
        mesh(&base, rel, 20 + k);
    }
    let lib = dir.join("lib.hsx");
    let o = run(&["index", p(&base), "-o", p(&lib), "--quiet", "--jobs", "1"]);
    assert!(o.status.success(), "{}", text(&o));
    lib
}

/// The index with every id set to 0: ids are the order shapes arrived in, which
/// concurrent writers do not fix; everything else must match.
fn without_ids(path: &Path) -> Index {
    let mut i = Index::open(path).unwrap();
    for s in &mut i.shapes {
        s.id = 0;
    }
    i
}

fn finish(c: Child) -> Output {
    c.wait_with_output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn eight_concurrent_adds_lose_nothing_and_equal_adding_one_by_one() {
    let dir = tempfile::tempdir().unwrap();
    let lib = base_library(dir.path());
    let seq = dir.path().join("seq.hsx");
    std::fs::copy(&lib, &seq).unwrap();
    let new = dir.path().join("new");
    let batches: Vec<Vec<String>> = (0..8)
        .map(|b| {
            (0..2)
                .map(|k| {
                    let rel = format!("c{}/s{b}-{k}.obj", b % 3);
                    p(&mesh(&new, &rel, b * 2 + k)).to_string()
                })
                .collect()
        })
        .collect();

    // All eight at once; each holds the lock 150 ms so they surely overlap.
    let children: Vec<Child> = batches
        .iter()
        .map(|files| {
            let mut a = vec!["add", p(&lib), "--root", p(&new), "--quiet", "-j", "1"];
            a.extend(files.iter().map(String::as_str));
            spawn(&a, Some(150))
        })
        .collect();
    let outs: Vec<Output> = children.into_iter().map(finish).collect();
    for o in &outs {
        assert!(o.status.success(), "{}", text(o));
    }
    let waited = outs
        .iter()
        .filter(|o| stderr(o).contains(&format!("waiting for the lock on {}", p(&lib))))
        .count();
    assert!(
        waited >= 1,
        "no writer ever waited: the race was not exercised"
    );

    // The same files added one by one in sorted order (to a copy, its own cache).
    let mut all: Vec<&String> = batches.iter().flatten().collect();
    all.sort();
    for f in &all {
        let o = run(&["add", p(&seq), "--root", p(&new), "--quiet", "-j", "1", f]);
        assert!(o.status.success(), "{}", text(&o));
    }
    let got = Index::open(&lib).unwrap();
    assert_eq!(got.shapes.len(), 4 + 16, "every shape is in the library");
    // Equal contents; the bytes differ only by the ids, which record arrival order:
    // give the concurrent result the sequential ids and the bytes are identical.
    assert_eq!(without_ids(&lib), without_ids(&seq));
    let want = std::fs::read(&seq).unwrap();
    let ids = Index::open(&seq).unwrap();
    let mut renumbered = got.clone();
    for s in &mut renumbered.shapes {
        s.id = ids.shape_by_path(&s.path).unwrap().id;
    }
    assert!(
        renumbered.to_bytes().unwrap() == want,
        "same ids, different bytes"
    );
    // Ids are still unique (validate() on open checks it) and new ones follow the base's.
    assert!(got.shapes.iter().all(|s| s.id < 20));
}

#[test]
fn add_and_remove_racing_both_apply() {
    let dir = tempfile::tempdir().unwrap();
    let lib = base_library(dir.path());
    let seq = dir.path().join("seq.hsx");
    std::fs::copy(&lib, &seq).unwrap();
    let new = dir.path().join("new");
    let f = mesh(&new, "egg/e0.obj", 3);
    let add = ["add", p(&lib), "--root", p(&new), "--quiet", p(&f)];
    let rm = ["remove", p(&lib), "long/l1.obj"];
    let a = spawn(&add, Some(300));
    let r = spawn(&rm, Some(300));
    let (a, r) = (finish(a), finish(r));
    assert!(a.status.success(), "{}", text(&a));
    assert!(r.status.success(), "{}", text(&r));
    assert!(
        stderr(&a).contains("waiting for the lock") || stderr(&r).contains("waiting for the lock"),
        "neither waited:\n{}\n{}",
        text(&a),
        text(&r)
    );
    for args in [&add[..], &rm[..]] {
        let mut args = args.to_vec();
        args[1] = p(&seq);
        let o = run(&args);
        assert!(o.status.success(), "{}", text(&o));
    }
    let got = Index::open(&lib).unwrap();
    assert!(
        got.shape_by_path("egg/e0.obj").is_some(),
        "the add was lost"
    );
    assert!(
        got.shape_by_path("long/l1.obj").is_none(),
        "the remove was lost"
    );
    assert_eq!(got.shapes.len(), 4);
    assert_eq!(without_ids(&lib), without_ids(&seq));
}

#[test]
fn index_over_a_library_that_an_add_is_writing_waits_and_replaces_it_after() {
    let dir = tempfile::tempdir().unwrap();
    let lib = base_library(dir.path());
    let new = dir.path().join("new");
    let f = mesh(&new, "egg/e0.obj", 5);
    let coll = dir.path().join("coll");
    for k in 0..3 {
        mesh(&coll, &format!("k/k{k}.obj"), 30 + k);
    }
    let mut add = spawn(
        &["add", p(&lib), "--root", p(&new), "--quiet", p(&f)],
        Some(3000),
    );
    wait_until_holding(&mut add, &lib);
    let index = spawn(&["index", p(&coll), "-o", p(&lib), "--quiet"], None);
    let (a, i) = (finish(add), finish(index));
    assert!(a.status.success(), "{}", text(&a));
    assert!(
        String::from_utf8_lossy(&a.stdout).contains("now holds 5 shape(s)"),
        "{}",
        text(&a)
    );
    assert!(i.status.success(), "{}", text(&i));
    assert!(
        stderr(&i).contains("waiting for the lock on") && stderr(&i).contains("held by pid"),
        "{}",
        text(&i)
    );
    // The index ran after the add: the library is exactly what indexing coll gives.
    let alone = dir.path().join("alone.hsx");
    let o = run(&["index", p(&coll), "-o", p(&alone), "--quiet"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(std::fs::read(&lib).unwrap() == std::fs::read(&alone).unwrap());
}

#[test]
fn a_killed_writer_leaves_the_old_library_and_no_stale_lock() {
    let dir = tempfile::tempdir().unwrap();
    let lib = base_library(dir.path());
    let old = std::fs::read(&lib).unwrap();
    let new = dir.path().join("new");
    let f = mesh(&new, "egg/e0.obj", 7);
    let g = mesh(&new, "egg/e1.obj", 8);
    let mut w = spawn(
        &["add", p(&lib), "--root", p(&new), "--quiet", p(&f)],
        Some(60_000),
    );
    wait_until_holding(&mut w, &lib);
    w.kill().unwrap(); // SIGKILL
    let status = w.wait().unwrap();
    assert!(!status.success());
    assert!(std::fs::read(&lib).unwrap() == old, "library changed");
    // The lock file still names the dead writer, yet the lock is free: --no-wait succeeds.
    assert!(std::fs::read_to_string(lock_path(&lib))
        .unwrap()
        .starts_with("pid "));
    let t0 = Instant::now();
    let o = run(&[
        "add",
        p(&lib),
        "--root",
        p(&new),
        "--quiet",
        "--no-wait",
        p(&g),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(!stderr(&o).contains("waiting"), "{}", text(&o));
    assert!(t0.elapsed() < Duration::from_secs(30));
    let got = Index::open(&lib).unwrap();
    assert_eq!(got.shapes.len(), 5);
    assert!(got.shape_by_path("egg/e1.obj").is_some());
    assert!(got.shape_by_path("egg/e0.obj").is_none());
}

#[test]
fn no_wait_names_the_holder_and_readers_never_wait() {
    let dir = tempfile::tempdir().unwrap();
    let lib = base_library(dir.path());
    let new = dir.path().join("new");
    let f = mesh(&new, "egg/e0.obj", 9);
    let mut holder = spawn(&["remove", p(&lib), "round/r0.obj"], Some(60_000));
    wait_until_holding(&mut holder, &lib);
    let who = format!("pid {}", holder.id());
    let attempts: [Vec<&str>; 3] = [
        vec!["add", p(&lib), "--no-wait", "--quiet", p(&f)],
        vec!["remove", p(&lib), "--no-wait", "long/l0.obj"],
        vec!["index", p(&new), "-o", p(&lib), "--no-wait", "--quiet"],
    ];
    for a in &attempts {
        let o = run(a);
        assert_eq!(o.status.code(), Some(1), "{}", text(&o));
        let e = stderr(&o);
        assert!(
            e.contains("is locked by another writer")
                && e.contains(&who)
                && e.contains(" UTC")
                && e.contains("--no-wait"),
            "{a:?}: {e}"
        );
    }
    // Readers do not take the lock: they finish while the writer still holds it.
    let o = run(&["info", p(&lib)]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("shapes       4 in 2 class(es)"));
    let o = run(&["query", p(&lib), p(&f), "-k", "2"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(holder.try_wait().unwrap().is_none(), "holder already gone");
    holder.kill().unwrap();
    holder.wait().unwrap();
    assert_eq!(Index::open(&lib).unwrap().shapes.len(), 4);
}

#[test]
fn a_writer_refuses_to_overwrite_a_library_changed_behind_its_back() {
    let dir = tempfile::tempdir().unwrap();
    let lib = base_library(dir.path());
    let new = dir.path().join("new");
    let f = mesh(&new, "egg/e0.obj", 11);
    let mut w = spawn(
        &["add", p(&lib), "--root", p(&new), "--quiet", p(&f)],
        Some(2000),
    );
    wait_until_holding(&mut w, &lib);
    // A program that ignores the lock replaces the library while the add works.
    let mut foreign = Index::open(&lib).unwrap();
    foreign.shapes.retain(|s| s.path != "round/r1.obj");
    foreign.refresh_idf();
    foreign.save(&lib).unwrap();
    let o = finish(w);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        stderr(&o).contains("changed on disk since this writer read it"),
        "{}",
        text(&o)
    );
    assert_eq!(Index::open(&lib).unwrap(), foreign, "the add overwrote it");
}

#[test]
fn two_indexers_sharing_one_cache_folder_agree() {
    let dir = tempfile::tempdir().unwrap();
    let coll = dir.path().join("coll");
    for k in 0..8 {
        mesh(&coll, &format!("c{}/m{k}.obj", k % 2), 40 + k);
    }
    let cache = dir.path().join("shared.cache");
    let (a, b) = (dir.path().join("a.hsx"), dir.path().join("b.hsx"));
    // Different outputs (so different locks): both compute the same entries at once.
    let run_one = |out: &Path| {
        spawn(
            &[
                "index",
                p(&coll),
                "-o",
                p(out),
                "--cache",
                p(&cache),
                "--quiet",
                "-j",
                "1",
            ],
            None,
        )
    };
    let (ca, cb) = (run_one(&a), run_one(&b));
    let (oa, ob) = (finish(ca), finish(cb));
    assert!(oa.status.success(), "{}", text(&oa));
    assert!(ob.status.success(), "{}", text(&ob));
    assert!(std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap());
    let entries: Vec<PathBuf> = std::fs::read_dir(&cache)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(
        entries.len(),
        8,
        "one entry per mesh, no temporary files: {entries:?}"
    );
    for e in &entries {
        assert_eq!(e.extension().and_then(|x| x.to_str()), Some("hsd"));
        heatseek_ingest::cache::check(e).unwrap();
    }
    // And both equal an index computed with no cache at all.
    let c = dir.path().join("c.hsx");
    let o = run(&["index", p(&coll), "-o", p(&c), "--no-cache", "--quiet"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(std::fs::read(&a).unwrap() == std::fs::read(&c).unwrap());
}
