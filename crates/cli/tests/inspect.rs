//! End-to-end tests of `heatseek inspect`: tables, JSON Lines, broken files among good
//! ones, exit codes.

use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_heatseek"))
}

fn bad(name: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../mesh/tests/bad")).join(name)
}

#[test]
fn table_for_a_real_mesh() {
    let cat = heatseek_suite::fixtures().pose("cat", "reference");
    let out = bin().arg("inspect").arg(&cat).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let row = |k: &str| {
        text.lines()
            .find(|l| l.trim_start().starts_with(k))
            .unwrap_or_else(|| panic!("no row {k} in\n{text}"))
            .split_whitespace()
            .last()
            .unwrap()
            .to_string()
    };
    assert_eq!(row("vertices"), "7207");
    assert_eq!(row("faces"), "14410");
    assert_eq!(row("edges"), "21615");
    assert_eq!(row("euler characteristic"), "2");
    assert_eq!(row("closed"), "yes");
    assert_eq!(row("repairs"), "none");
}

#[test]
fn json_lines_with_a_broken_file_in_the_middle() {
    let horse = heatseek_suite::fixtures().pose("horse", "reference");
    let out = bin()
        .args(["inspect", "--json"])
        .arg(&horse)
        .arg(bad("off_index_out_of_range.off"))
        .arg(bad("stl_ascii_weld.stl"))
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(1),
        "a failed file makes the exit code non-zero"
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3, "one JSON object per file:\n{text}");
    let horse_facts = &lines[0]["report"]["facts"];
    assert_eq!(lines[0]["ok"], true);
    assert_eq!(horse_facts["vertices"], 8431);
    assert_eq!(horse_facts["faces"], 16843);
    assert_eq!(horse_facts["boundary_edges"], 19);
    assert_eq!(lines[1]["ok"], false);
    assert_eq!(lines[1]["error"]["kind"], "index_out_of_range");
    assert_eq!(lines[1]["error"]["location"]["line"], 6);
    let msg = lines[1]["error"]["message"].as_str().unwrap();
    assert!(
        msg.contains("off_index_out_of_range.off") && msg.contains("line 6"),
        "{msg}"
    );
    assert_eq!(lines[2]["ok"], true);
    assert_eq!(lines[2]["report"]["repairs"]["welded_vertices"], 2);
}

#[test]
fn table_mode_reports_errors_on_stderr_and_goes_on() {
    let out = bin()
        .arg("inspect")
        .arg(bad("ply_ascii_nan.ply"))
        .arg(bad("off_zero_area.off"))
        .arg(bad("does_not_exist.obj"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stdout = String::from_utf8(out.stdout).unwrap();
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(
        stderr.contains("ply_ascii_nan.ply: line 11: coordinate is NaN"),
        "{stderr}"
    );
    assert!(
        stderr.contains("does_not_exist.obj: cannot read"),
        "{stderr}"
    );
    assert!(stderr.contains("2 of 3 files failed"), "{stderr}");
    assert!(stdout.contains("zero-area faces dropped"), "{stdout}");
}

#[test]
fn all_good_exits_zero_and_help_explains() {
    let out = bin()
        .arg("inspect")
        .arg(bad("ply_binary_le_quad.ply"))
        .output()
        .unwrap();
    assert!(out.status.success());
    let help = bin().args(["inspect", "--help"]).output().unwrap();
    let help = String::from_utf8(help.stdout).unwrap();
    for needle in ["--json", "Exit status", "FILE"] {
        assert!(help.contains(needle), "help lacks {needle}:\n{help}");
    }
    let none = bin().arg("inspect").output().unwrap();
    assert!(!none.status.success(), "no files is a usage error");
}
