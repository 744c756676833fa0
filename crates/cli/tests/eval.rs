//! End-to-end tests of `heatseek eval` and `heatseek demo` on small generated collections
//! (two classes of bumped ellipsoids, 642 vertices each), plus leave-one-out on the
//! bundled poses and, as an extra, on the shared ones.

use std::path::Path;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_heatseek"))
}

/// An ellipsoid with semi-axes `axes`, bumped by a phase (a "pose"), as OBJ.
fn ellipsoid(path: &Path, axes: [f64; 3], phase: f64, scale: f64) {
    let mut m = heatseek_mesh::subdivide::icosphere(3);
    for p in &mut m.positions {
        let bump = 1.0 + 0.03 * (3.0 * p[0] + phase).sin();
        for i in 0..3 {
            p[i] *= axes[i] * bump * scale;
        }
    }
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    heatseek_mesh::io::write(path, &m, heatseek_mesh::io::Format::Obj).unwrap();
}

const ROUND: [f64; 3] = [1.0, 1.0, 0.9];
const LONG: [f64; 3] = [3.0, 0.6, 0.5];

/// round/ and long/ with `n` poses each.
fn collection(dir: &Path, n: usize) {
    for i in 0..n {
        ellipsoid(
            &dir.join(format!("round/round-{i}.obj")),
            ROUND,
            i as f64,
            1.0,
        );
        ellipsoid(&dir.join(format!("long/long-{i}.obj")), LONG, i as f64, 1.0);
    }
}

fn run(cmd: &mut Command) -> (bool, String, String) {
    let out = cmd.output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn eval_writes_report_with_both_protocols_and_baseline() {
    let tmp = tempfile::tempdir().unwrap();
    let coll = tmp.path().join("coll");
    collection(&coll, 4);
    let out = tmp.path().join("report");
    let (ok, stdout, stderr) = run(bin()
        .arg("eval")
        .arg(&coll)
        .arg("--out")
        .arg(&out)
        .args([
            "--variants",
            "scale,noise",
            "--strengths",
            "2,5",
            "-q",
            "-j",
            "2",
        ])
        .args(["--eigenpairs", "30", "--vocab-size", "8"]));
    assert!(ok, "stdout:\n{stdout}\nstderr:\n{stderr}");
    assert!(
        stdout.contains("| Protocol 1: leave-one-out | SI-HKS | 8 |"),
        "{stdout}"
    );
    assert!(
        stdout.contains("| Protocol 2: variants | HKS | 32 |"),
        "{stdout}"
    );

    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for want in [
        "## Summary",
        "### mAP by kind and strength (SI-HKS / HKS)",
        "| scale |",
        "| noise |",
        "scale: 2 = ×10, 5 = ×1.0e6",
        "![P/R curves](pr_loo.svg)",
        "![mAP against strength](map_vs_strength_variants.svg)",
        "## Time per stage",
        "index the collection (ingest)",
    ] {
        assert!(md.contains(want), "report.md lacks {want:?}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let p2 = &json["protocols"][1];
    assert_eq!(p2["id"], "variants");
    // 8 originals + 8 sources x 2 kinds x 2 strengths.
    assert_eq!(p2["database"], 8 + 32);
    let si = &p2["methods"][0];
    assert_eq!(si["method"], "SI-HKS");
    // Scale x10 (strength 2) and x10^6 (strength 5, rescaled into the τ window by a power
    // of two): heatseek keeps the classes apart; the HKS baseline does not.
    for strength in ["2", "5"] {
        let si_scale = si["per_kind_strength"]["scale"][strength]["map"]
            .as_f64()
            .unwrap();
        let hk_scale = p2["methods"][1]["per_kind_strength"]["scale"][strength]["map"]
            .as_f64()
            .unwrap();
        assert!(si_scale > 0.9, "SI-HKS mAP on scale {strength}: {si_scale}");
        assert!(
            si_scale > hk_scale,
            "scale {strength}: SI-HKS {si_scale} <= HKS {hk_scale}"
        );
    }
    for f in [
        "pr_loo.svg",
        "pr_variants.svg",
        "map_vs_strength_variants.svg",
    ] {
        let svg = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(svg.contains("<svg") && svg.contains("SI-HKS"), "{f}");
    }
}

#[test]
fn eval_rejects_bad_arguments_clearly() {
    let tmp = tempfile::tempdir().unwrap();
    let (ok, _, err) = run(bin()
        .arg("eval")
        .arg(tmp.path().join("nope"))
        .arg("--out")
        .arg(tmp.path().join("r")));
    assert!(!ok);
    assert!(err.contains("nope"), "{err}");

    let coll = tmp.path().join("c");
    collection(&coll, 2);
    let (ok, _, err) = run(bin()
        .arg("eval")
        .arg(&coll)
        .arg("--out")
        .arg(tmp.path().join("r"))
        .args(["--variants", "melt"]));
    assert!(!ok);
    assert!(err.contains("unknown variant kind \"melt\""), "{err}");
    let (ok, _, err) = run(bin()
        .arg("eval")
        .arg(&coll)
        .arg("--out")
        .arg(tmp.path().join("r"))
        .args(["--strengths", "0..7"]));
    assert!(!ok);
    assert!(err.contains("strengths must lie in 1..5"), "{err}");
    // A baseline dimension that once aborted on its allocation is refused by name.
    let (ok, _, err) = run(bin()
        .arg("eval")
        .arg(&coll)
        .arg("--out")
        .arg(tmp.path().join("r"))
        .args(["--hks-times", "100000000000", "-q"]));
    assert!(!ok);
    assert!(
        err.contains("HKS times asked for the baseline, at most"),
        "{err}"
    );
    let (ok, _, err) = run(bin()
        .arg("eval")
        .arg(&coll)
        .arg("--out")
        .arg(tmp.path().join("r"))
        .args(["-j", "100000", "-q"]));
    assert!(!ok);
    assert!(err.contains("worker threads asked for, at most"), "{err}");
    // A wrapped error is said once, not once per level that repeats it.
    let (ok, _, err) = run(bin()
        .arg("eval")
        .arg(&coll)
        .arg("--out")
        .arg(tmp.path().join("r"))
        .args([
            "--vocab-size",
            "100000000",
            "--variants",
            "scale",
            "--strengths",
            "1",
            "-q",
        ]));
    assert!(!ok);
    assert_eq!(err.matches("descriptor samples").count(), 1, "{err}");
}

#[test]
fn demo_ranks_queries_and_summarises() {
    let tmp = tempfile::tempdir().unwrap();
    let lib = tmp.path().join("index");
    collection(&lib, 3);
    let q = tmp.path().join("queries");
    // A scaled round one (named by class) and a long one in a class folder.
    ellipsoid(&q.join("round-7-scale.obj"), ROUND, 7.0, 10.0);
    ellipsoid(&q.join("long/any.obj"), LONG, 9.0, 0.2);
    let work = tmp.path().join("work");
    let (ok, stdout, stderr) = run(bin()
        .arg("demo")
        .arg("--library")
        .arg(&lib)
        .arg("--queries")
        .arg(&q)
        .arg("--work")
        .arg(&work));
    assert!(ok, "stdout:\n{stdout}\nstderr:\n{stderr}");
    assert!(stdout.contains("indexed 6 shapes of 2 classes"), "{stdout}");
    assert!(
        stdout.contains("query round-7-scale.obj  (intended: round)"),
        "{stdout}"
    );
    assert!(
        stdout.contains("query long/any.obj  (intended: long)"),
        "{stdout}"
    );
    assert!(
        stdout.contains("summary over 2 of 2 queries: mAP 1.000  NN 1.000"),
        "{stdout}"
    );
    assert!(work.join("library.hsx").is_file());
    // The top hit of each query is of its class (the rank table marks hits of the class).
    let top_lines: Vec<&str> = stdout
        .lines()
        .filter(|l| l.trim_start().starts_with("1  "))
        .collect();
    assert_eq!(top_lines.len(), 2, "{stdout}");
    assert!(top_lines.iter().all(|l| l.ends_with("  *")), "{stdout}");
}

#[test]
fn demo_explains_a_missing_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let (ok, _, err) = run(bin()
        .arg("demo")
        .arg("--library")
        .arg(tmp.path().join("none")));
    assert!(!ok);
    assert!(
        err.contains("library folder") && err.contains("none"),
        "{err}"
    );
}

/// The bundled poses (3 per class), leave-one-out only: three classes that SI-HKS separates.
#[test]
fn eval_leave_one_out_on_fixture_poses() {
    leave_one_out(&heatseek_suite::fixtures().poses_dir(), 3);
}

/// The same on 4 of the shared poses per class (OBJ input).
#[test]
fn extra_eval_leave_one_out_on_shared_poses() {
    let Some(shared) = heatseek_suite::shared() else {
        return;
    };
    leave_one_out(&shared.poses_dir(), 4);
}

fn leave_one_out(poses: &Path, per_class: usize) {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("r");
    let (ok, stdout, stderr) = run(bin().arg("eval").arg(poses).arg("--out").arg(&out).args([
        "--variants",
        "none",
        "--per-class",
        &per_class.to_string(),
        "-q",
    ]));
    assert!(ok, "stdout:\n{stdout}\nstderr:\n{stderr}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let si = &json["protocols"][0]["methods"][0];
    assert_eq!(si["overall"]["queries"], 3 * per_class);
    let map = si["overall"]["map"].as_f64().unwrap();
    assert!(
        map > 0.8,
        "SI-HKS leave-one-out mAP on 3 x {per_class} poses: {map}"
    );
}
