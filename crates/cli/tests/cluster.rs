//! `heatseek index --cluster` and `heatseek add --cluster` (issue 18): 2 and 3 processes
//! of the binary on 127.0.0.1 write the file that single-process `heatseek index` / `add`
//! writes, byte for byte, for the bundled poses plus files from the bad-input corpus
//! (skipped and refined ones alike); a process killed mid-run ends the run on every
//! process with the message, the previous index stays as it was, and the rerun completes
//! from the descriptor cache; a process stopped mid-run (SIGSTOP: its sockets stay open)
//! ends it within the stall deadline.
//!
//! Small parameters (K = 20 eigenpairs, a 3000-row vocabulary sample) keep each run at a
//! few seconds; every child is killed if it outlives `LIMIT`.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// No run of the test takes this long on 2 loaded cores; a child still alive then is a
/// hang, and is killed.
const LIMIT: Duration = Duration::from_secs(180);

/// The parameters every run gets (the same everywhere, as the cluster requires).
const PARAMS: [&str; 5] = ["--k", "20", "--sample-cap", "3000", "-q"];

/// Bad-input files: unreadable ones (skipped with their reason) and coarse ones that load
/// and are refined before their eigensolve.
const BAD: [&str; 7] = [
    "obj_nan.obj",
    "off_bad_header.off",
    "ply_binary_le_truncated.ply",
    "stl_ascii_only_degenerate.stl",
    "obj_index_out_of_range.obj",
    "off_modelnet_quirk_quad.off",
    "obj_groups_weld.obj",
];

fn p(x: &Path) -> &str {
    x.to_str().unwrap()
}

/// `heatseek index COLL -o OUT --cluster HOSTS --process I`, then `extra`.
fn cluster_index<'a>(
    coll: &'a Path,
    out: &'a Path,
    hosts: &'a Path,
    process: &'a str,
    extra: &[&'a str],
) -> Vec<&'a str> {
    let mut args = vec![
        "index",
        p(coll),
        "-o",
        p(out),
        "--cluster",
        p(hosts),
        "--process",
        process,
    ];
    args.extend_from_slice(extra);
    args
}

/// The bundled poses (class folders) and a `bad/` folder of corpus files.
fn collection(dir: &Path) -> PathBuf {
    let root = dir.join("coll");
    let poses = heatseek_suite::fixtures().poses_dir();
    for class in ["cat", "horse", "lion"] {
        std::fs::create_dir_all(root.join(class)).unwrap();
        for e in std::fs::read_dir(poses.join(class)).unwrap() {
            let e = e.unwrap();
            std::fs::copy(e.path(), root.join(class).join(e.file_name())).unwrap();
        }
    }
    let bad = Path::new(env!("CARGO_MANIFEST_DIR")).join("../mesh/tests/bad");
    std::fs::create_dir_all(root.join("bad")).unwrap();
    for f in BAD {
        std::fs::copy(bad.join(f), root.join("bad").join(f)).unwrap();
    }
    root
}

/// `n` free ports on 127.0.0.1 (bound, read, released).
fn free_ports(n: usize) -> Vec<u16> {
    let ls: Vec<std::net::TcpListener> = (0..n)
        .map(|_| std::net::TcpListener::bind("127.0.0.1:0").unwrap())
        .collect();
    ls.iter().map(|l| l.local_addr().unwrap().port()).collect()
}

fn hostfile(dir: &Path, n: usize) -> PathBuf {
    let path = dir.join(format!("hosts{n}.txt"));
    let mut text = String::from("# one host:port a line, in process order\n");
    for port in free_ports(n) {
        text.push_str(&format!("127.0.0.1:{port}\n"));
    }
    std::fs::write(&path, text).unwrap();
    path
}

struct Proc {
    child: Child,
    out: PathBuf,
    err: PathBuf,
}

impl Proc {
    fn spawn(args: &[&str], logs: &Path, name: &str) -> Proc {
        Self::spawn_env(args, &[], logs, name)
    }

    fn spawn_env(args: &[&str], env: &[(&str, &str)], logs: &Path, name: &str) -> Proc {
        let out = logs.join(format!("{name}.out"));
        let err = logs.join(format!("{name}.err"));
        let child = Command::new(env!("CARGO_BIN_EXE_heatseek"))
            .args(args)
            .envs(env.iter().copied())
            .stdin(Stdio::null())
            .stdout(File::create(&out).unwrap())
            .stderr(File::create(&err).unwrap())
            .spawn()
            .expect("spawn heatseek");
        Proc { child, out, err }
    }

    /// Waits for the exit (killing the child after `limit`): status, stdout, stderr.
    fn wait(mut self, limit: Duration) -> (ExitStatus, String, String) {
        let t0 = Instant::now();
        let status = loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                break s;
            }
            if t0.elapsed() > limit {
                let _ = self.child.kill();
                let _ = self.child.wait();
                panic!(
                    "heatseek still running after {limit:?}; stderr:\n{}",
                    std::fs::read_to_string(&self.err).unwrap_or_default()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        (
            status,
            std::fs::read_to_string(&self.out).unwrap_or_default(),
            std::fs::read_to_string(&self.err).unwrap_or_default(),
        )
    }
}

fn single(coll: &Path, out: &Path, logs: &Path) -> Vec<u8> {
    let mut args = vec!["index", p(coll), "-o", p(out), "--no-cache"];
    args.extend(PARAMS);
    let (st, o, e) = Proc::spawn(&args, logs, "single").wait(LIMIT);
    assert!(st.success(), "single-process index failed:\n{o}\n{e}");
    std::fs::read(out).unwrap()
}

/// Starts every process of a run (process 0 last, so that it is not always first).
fn start(
    coll: &Path,
    out: &Path,
    hosts: &Path,
    n: usize,
    extra: &[&str],
    logs: &Path,
    tag: &str,
) -> Vec<Proc> {
    let mut procs: Vec<(usize, Proc)> = (0..n)
        .rev()
        .map(|i| {
            let i_s = i.to_string();
            let mut args = cluster_index(coll, out, hosts, &i_s, &["--connect-timeout", "60"]);
            args.extend(PARAMS);
            args.extend(extra);
            (i, Proc::spawn(&args, logs, &format!("{tag}-p{i}")))
        })
        .collect();
    procs.sort_by_key(|x| x.0);
    procs.into_iter().map(|x| x.1).collect()
}

fn run_cluster(
    coll: &Path,
    out: &Path,
    hosts: &Path,
    n: usize,
    extra: &[&str],
    logs: &Path,
    tag: &str,
) -> Vec<(ExitStatus, String, String)> {
    start(coll, out, hosts, n, extra, logs, tag)
        .into_iter()
        .map(|pr| pr.wait(LIMIT))
        .collect()
}

#[test]
fn two_and_three_processes_write_the_single_process_index_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path();
    let coll = collection(dir.path());
    let want = single(&coll, &dir.path().join("single.hsx"), logs);
    let index = heatseek_index::Index::from_bytes(&want, Path::new("single.hsx")).unwrap();
    assert_eq!(
        index.shapes.len(),
        9 + 2,
        "9 poses and 2 refined coarse meshes"
    );
    assert_eq!(index.skipped.len(), 5, "{:?}", index.skipped);

    // 2 processes x 1 worker, sharing a descriptor cache.
    let out2 = dir.path().join("two.hsx");
    let cache = dir.path().join("shared.cache");
    let hosts2 = hostfile(dir.path(), 2);
    let extra = ["--cache", p(&cache)];
    let res = run_cluster(&coll, &out2, &hosts2, 2, &extra, logs, "two");
    for (i, (st, o, e)) in res.iter().enumerate() {
        assert!(st.success(), "process {i} failed:\n{o}\n{e}");
    }
    assert!(res[0].1.contains("indexed 11 shape(s)"), "{}", res[0].1);
    assert!(res[0].1.contains("skipped 5 file(s)"), "{}", res[0].1);
    assert!(res[0].1.contains("bad/obj_nan.obj"), "{}", res[0].1);
    assert!(res[1].1.contains("process 1: read"), "{}", res[1].1);
    assert!(
        std::fs::read(&out2).unwrap() == want,
        "2 processes: the index differs from the single-process one"
    );

    // 3 processes x 2 workers, no cache: descriptors stay in each worker's memory between
    // the passes.
    let out3 = dir.path().join("three.hsx");
    let hosts3 = hostfile(dir.path(), 3);
    let extra = ["--no-cache", "--workers", "2"];
    let res = run_cluster(&coll, &out3, &hosts3, 3, &extra, logs, "three");
    for (i, (st, o, e)) in res.iter().enumerate() {
        assert!(st.success(), "process {i} failed:\n{o}\n{e}");
    }
    assert!(
        res[0].1.contains("3 process(es) × 2 worker(s)"),
        "{}",
        res[0].1
    );
    assert!(
        std::fs::read(&out3).unwrap() == want,
        "3 processes x 2 workers: the index differs from the single-process one"
    );
    assert!(!dir.path().join("three.hsx.cache").exists());
}

#[test]
fn a_killed_process_ends_the_run_everywhere_and_the_rerun_completes_from_the_cache() {
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path();
    let coll = collection(dir.path());
    let lib = dir.path().join("lib.hsx");
    let want = single(&coll, &lib, logs);
    let hosts = hostfile(dir.path(), 3);
    let cache = dir.path().join("lib.cache");
    let extra = ["--cache", p(&cache), "--json"];

    let mut procs = start(&coll, &lib, &hosts, 3, &extra, logs, "killed");
    // Mid-run: once pass 1 has written a first descriptor to the shared cache.
    let t0 = Instant::now();
    loop {
        let entries = std::fs::read_dir(&cache)
            .map(|d| {
                d.filter_map(Result::ok)
                    .filter(|e| e.path().extension().is_some_and(|x| x == "hsd"))
                    .count()
            })
            .unwrap_or(0);
        if entries > 0 {
            break;
        }
        if let Some(s) = procs[2].child.try_wait().unwrap() {
            panic!("process 2 exited ({s}) before pass 1 wrote anything");
        }
        assert!(t0.elapsed() < LIMIT, "no cache entry appeared");
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut victim = procs.pop().unwrap();
    victim.child.kill().unwrap();
    victim.child.wait().unwrap();
    let killed_at = Instant::now();
    for (i, pr) in procs.into_iter().enumerate() {
        let (st, o, e) = pr.wait(LIMIT);
        assert!(
            !st.success(),
            "process {i} succeeded without process 2:\n{o}\n{e}"
        );
        assert_eq!(st.code(), Some(1), "process {i}:\n{e}");
        assert!(
            e.contains("lost the connection to process 2") && e.contains("no index is written"),
            "process {i} does not say what happened:\n{e}"
        );
    }
    // Bounded: the survivors stop within the grace period (plus start-up slack).
    let waited = killed_at.elapsed();
    assert!(
        waited < heatseek_cluster::GRACE + Duration::from_secs(20),
        "the survivors took {waited:?} to stop"
    );
    assert!(
        std::fs::read(&lib).unwrap() == want,
        "the previous index was changed by the failed run"
    );

    // The rerun: the same index, some descriptors from the cache.
    let res = run_cluster(&coll, &lib, &hosts, 3, &extra, logs, "rerun");
    for (i, (st, o, e)) in res.iter().enumerate() {
        assert!(st.success(), "rerun process {i} failed:\n{o}\n{e}");
    }
    let summary: serde_json::Value = serde_json::from_str(res[0].1.trim()).unwrap();
    let hits = summary["summary"]["cache_hits"].as_u64().unwrap();
    assert!(
        hits >= 1,
        "the rerun took nothing from the cache: {summary}"
    );
    assert!(
        std::fs::read(&lib).unwrap() == want,
        "the rerun's index differs from the single-process one"
    );
}

#[test]
fn cluster_arguments_are_checked_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let coll = collection(dir.path());
    let out = dir.path().join("x.hsx");
    let run = |args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_heatseek"))
            .args(args)
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    // A malformed host file.
    let bad = dir.path().join("bad-hosts.txt");
    std::fs::write(&bad, "127.0.0.1:1\nnot an address\n").unwrap();
    let (code, e) = run(&cluster_index(&coll, &out, &bad, "0", &[]));
    assert_eq!(code, Some(1), "{e}");
    assert!(e.contains("line 2: expected host:port"), "{e}");
    // A process index beyond the host file.
    let hosts = hostfile(dir.path(), 2);
    let (code, e) = run(&cluster_index(&coll, &out, &hosts, "5", &[]));
    assert_eq!(code, Some(1), "{e}");
    assert!(e.contains("--process 5 is not in the host file"), "{e}");
    // A process that never comes: process 1 gives up at its deadline, naming process 0.
    let t0 = Instant::now();
    let (code, e) = run(&cluster_index(
        &coll,
        &out,
        &hosts,
        "1",
        &["--connect-timeout", "2"],
    ));
    assert_eq!(code, Some(1), "{e}");
    assert!(e.contains("cannot connect to process 0"), "{e}");
    assert!(t0.elapsed() < Duration::from_secs(30));
    assert!(!out.exists());
    // Processes with different parameters refuse each other.
    let logs = dir.path();
    let i0 = cluster_index(&coll, &out, &hosts, "0", &["--no-cache", "--k", "20"]);
    let i1 = cluster_index(&coll, &out, &hosts, "1", &["--no-cache", "--k", "21"]);
    let a = Proc::spawn(&i0, logs, "mismatch-p0");
    let b = Proc::spawn(&i1, logs, "mismatch-p1");
    for (i, (st, _, e)) in [a.wait(LIMIT), b.wait(LIMIT)].into_iter().enumerate() {
        assert_eq!(st.code(), Some(1), "process {i}: {e}");
        assert!(
            e.contains("parameters or file list differ"),
            "process {i}: {e}"
        );
    }
    assert!(!out.exists());
}

/// `heatseek add --cluster`: a library of the cats and horses, then the lions, the
/// bad-input files and a replaced cat added by 2 processes (process 0 showing its live
/// progress) and by single-process `heatseek add`: the same file, byte for byte.
#[test]
fn add_with_two_processes_writes_the_single_process_library_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path();
    let coll = collection(dir.path());
    // The library before the add: cat and horse only.
    let first = dir.path().join("first");
    for class in ["cat", "horse"] {
        std::fs::create_dir_all(first.join(class)).unwrap();
        for e in std::fs::read_dir(coll.join(class)).unwrap() {
            let e = e.unwrap();
            std::fs::copy(e.path(), first.join(class).join(e.file_name())).unwrap();
        }
    }
    let base = dir.path().join("base.hsx");
    let mut args = vec!["index", p(&first), "-o", p(&base), "--no-cache"];
    args.extend(PARAMS);
    let (st, o, e) = Proc::spawn(&args, logs, "base").wait(LIMIT);
    assert!(st.success(), "base index failed:\n{o}\n{e}");
    let mut files: Vec<PathBuf> = Vec::new();
    for class in ["lion", "bad"] {
        let mut f: Vec<PathBuf> = std::fs::read_dir(coll.join(class))
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        f.sort();
        files.extend(f);
    }
    let cat = std::fs::read_dir(coll.join("cat")).unwrap().next().unwrap();
    files.push(cat.unwrap().path());
    let files: Vec<&str> = files.iter().map(|f| p(f)).collect();
    let add = |lib: &Path| -> Vec<String> {
        let mut a: Vec<String> = vec![
            "add".into(),
            p(lib).into(),
            "--root".into(),
            p(&coll).into(),
        ];
        a.extend(files.iter().map(|f| f.to_string()));
        a
    };

    let single = dir.path().join("single.hsx");
    std::fs::copy(&base, &single).unwrap();
    let args = add(&single);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let (st, o, e) = Proc::spawn(&[&args[..], &["-q"]].concat(), logs, "add-single").wait(LIMIT);
    assert!(st.success(), "single-process add failed:\n{o}\n{e}");
    let want = std::fs::read(&single).unwrap();
    assert!(o.contains("indexed 6 shape(s) this run"), "{o}");
    assert!(o.contains("skipped 5 file(s)"), "{o}");

    let two = dir.path().join("two.hsx");
    std::fs::copy(&base, &two).unwrap();
    let hosts = hostfile(dir.path(), 2);
    let args = add(&two);
    let mut procs = Vec::new();
    for i in [1, 0] {
        let i_s = i.to_string();
        let mut a: Vec<&str> = args.iter().map(String::as_str).collect();
        a.extend([
            "--cluster",
            p(&hosts),
            "--process",
            &i_s,
            "--connect-timeout",
            "60",
        ]);
        if i == 1 {
            a.push("-q");
        }
        // Process 0 prints its progress lines every 5 heartbeats of 20 ms.
        let env = [("HEATSEEK_CLUSTER_TICK_MS", "20")];
        procs.push(Proc::spawn_env(&a, &env, logs, &format!("add-two-p{i}")));
    }
    let res: Vec<_> = procs.into_iter().map(|pr| pr.wait(LIMIT)).collect();
    let (p1, p0) = (&res[0], &res[1]);
    assert!(p0.0.success(), "process 0 failed:\n{}\n{}", p0.1, p0.2);
    assert!(p1.0.success(), "process 1 failed:\n{}\n{}", p1.1, p1.2);
    assert!(p0.1.contains("indexed 6 shape(s) this run"), "{}", p0.1);
    assert!(p0.1.contains("[index]"), "the library's window: {}", p0.1);
    assert!(p1.1.contains("process 0 wrote"), "{}", p1.1);
    assert!(
        std::fs::read(&two).unwrap() == want,
        "2 processes: the library differs from the single-process add"
    );
    // Live progress of pass 1 on process 0, per process.
    assert!(
        p0.2.lines().any(|l| l.starts_with("cluster: pass 1: ")
            && l.contains(" shapes after ")
            && l.contains("(process 0: ")
            && l.contains(", process 1: ")),
        "no progress line for pass 1:\n{}",
        p0.2
    );
}

/// A process that stops answering but keeps its sockets open (SIGSTOP): the others end
/// within the stall deadline (`--stall-timeout 5`) with the message, no index written.
#[cfg(unix)]
#[test]
fn a_stopped_process_ends_the_run_within_the_stall_deadline() {
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path();
    let coll = collection(dir.path());
    let lib = dir.path().join("lib.hsx");
    std::fs::write(&lib, b"the previous index").unwrap();
    let hosts = hostfile(dir.path(), 3);
    let cache = dir.path().join("lib.cache");
    let extra = ["--cache", p(&cache), "--stall-timeout", "5"];
    let mut procs = start(&coll, &lib, &hosts, 3, &extra, logs, "stopped");
    // Mid-run: once pass 1 has written a first descriptor to the shared cache.
    let t0 = Instant::now();
    while std::fs::read_dir(&cache).map(|d| d.count()).unwrap_or(0) == 0 {
        if let Some(s) = procs[2].child.try_wait().unwrap() {
            panic!("process 2 exited ({s}) before pass 1 wrote anything");
        }
        assert!(t0.elapsed() < LIMIT, "no cache entry appeared");
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut victim = procs.pop().unwrap();
    let pid = victim.child.id().to_string();
    let st = Command::new("kill").args(["-STOP", &pid]).status().unwrap();
    assert!(st.success(), "kill -STOP failed");
    let stopped_at = Instant::now();
    let mut waited = Duration::ZERO;
    // Every survivor ends with a loss. The first to reach the deadline names process 2
    // as stopped; the other may instead see that survivor's sockets close just before its
    // own deadline (under load), and then names it.
    let mut stalled = 0;
    let mut errs = Vec::new();
    for (i, pr) in procs.into_iter().enumerate() {
        let (st, o, e) = pr.wait(LIMIT);
        waited = waited.max(stopped_at.elapsed());
        assert_eq!(st.code(), Some(1), "process {i}:\n{o}\n{e}");
        assert!(
            e.contains("lost the connection to process") && e.contains("no index is written"),
            "process {i} does not say what happened:\n{e}"
        );
        if e.contains("lost the connection to process 2") && e.contains("stopped answering") {
            stalled += 1;
        }
        errs.push(e);
    }
    assert!(
        stalled >= 1,
        "no survivor names the stopped process:\n{errs:#?}"
    );
    let _ = victim.child.kill();
    let _ = victim.child.wait();
    eprintln!("survivors of the SIGSTOP ended {waited:?} after it");
    // The stall deadline (5 s) plus slack for a loaded machine; the grace period is not
    // needed, the survivors' workers stop at once.
    assert!(
        waited < Duration::from_secs(5) + heatseek_cluster::GRACE + Duration::from_secs(10),
        "the survivors took {waited:?} to stop"
    );
    assert_eq!(std::fs::read(&lib).unwrap(), b"the previous index");
}

/// The 31 shared poses (only with `HEATSEEK_SHARED_DATA`; a missing file is a failure):
/// 2 processes × 1 worker write the single-process index byte for byte, and process 0
/// shows the live progress of passes 0 and 1 per process. `--k 20 --sample-cap 3000`
/// keep it at ≈ 30 s on 2 loaded cores (each run ≈ 13 s).
#[test]
fn extra_two_processes_index_the_31_shared_poses_byte_for_byte() {
    let Some(data) = heatseek_suite::shared() else {
        return;
    };
    let poses = data.poses();
    assert_eq!(poses.len(), 31, "the shared poses");
    let coll = data.poses_dir();
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path();
    let want = single(&coll, &dir.path().join("single.hsx"), logs);
    let index = heatseek_index::Index::from_bytes(&want, Path::new("single.hsx")).unwrap();
    assert_eq!(index.shapes.len(), 31);

    let out = dir.path().join("two.hsx");
    let hosts = hostfile(dir.path(), 2);
    let mut procs = Vec::new();
    for i in [1, 0] {
        let i_s = i.to_string();
        let mut a = cluster_index(&coll, &out, &hosts, &i_s, &["--no-cache"]);
        a.extend(&PARAMS[..4]);
        if i == 1 {
            a.push("-q");
        }
        let env = [("HEATSEEK_CLUSTER_TICK_MS", "20")];
        procs.push(Proc::spawn_env(&a, &env, logs, &format!("shared-p{i}")));
    }
    let res: Vec<_> = procs.into_iter().map(|pr| pr.wait(LIMIT)).collect();
    for (st, o, e) in &res {
        assert!(st.success(), "a process failed:\n{o}\n{e}");
    }
    assert!(res[1].1.contains("indexed 31 shape(s)"), "{}", res[1].1);
    assert!(
        std::fs::read(&out).unwrap() == want,
        "2 processes: the index of the 31 shared poses differs from the single-process one"
    );
    let err = &res[1].2;
    for (pass, unit) in [(0, "files"), (1, "shapes")] {
        let head = format!("cluster: pass {pass}: ");
        assert!(
            err.lines().any(|l| l.starts_with(&head)
                && l.contains(&format!(" {unit} after "))
                && l.contains("(process 0: ")
                && l.contains(", process 1: ")),
            "no progress line for pass {pass}:\n{err}"
        );
    }
}
