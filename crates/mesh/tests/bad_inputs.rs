//! The bad-input corpus (tests/bad/, written by tests/bad/make_corpus.py): each file must
//! give exactly the error kind (and where) or the repair count listed here.

use std::path::PathBuf;

use heatseek_mesh::{load, ErrorKind as K, Location, Repairs};

enum Expect {
    /// Refused with this kind, at this location (None: don't care).
    Err(K, Option<Location>),
    /// Loaded; the closure checks the repair counts; (vertices, faces) after repair.
    Ok(fn(&Repairs) -> bool, usize, usize),
}
use Expect::*;

fn line(n: usize) -> Option<Location> {
    Some(Location::Line(n))
}
fn elem(name: &str, index: usize) -> Option<Location> {
    Some(Location::Element {
        name: name.into(),
        index,
    })
}

fn cases() -> Vec<(&'static str, Expect)> {
    vec![
        ("obj_empty.obj", Err(K::Empty, Some(Location::File))),
        ("obj_only_comments.obj", Err(K::Empty, Some(Location::File))),
        ("obj_no_faces.obj", Err(K::NoFaces, Some(Location::File))),
        (
            "obj_index_out_of_range.obj",
            Err(K::IndexOutOfRange, line(4)),
        ),
        ("obj_index_zero.obj", Err(K::IndexOutOfRange, line(4))),
        ("obj_negative_too_far.obj", Err(K::IndexOutOfRange, line(4))),
        ("obj_nan.obj", Err(K::NonFinite, line(2))),
        ("obj_inf.obj", Err(K::NonFinite, line(3))),
        ("obj_bad_coord.obj", Err(K::Syntax, line(2))),
        ("obj_two_coords.obj", Err(K::Syntax, line(2))),
        ("obj_bad_face_token.obj", Err(K::Syntax, line(4))),
        (
            "obj_repeated_index.obj",
            Ok(
                |r| r.repeated_index_faces_dropped == 1 && r.unreferenced_vertices_removed == 1,
                3,
                1,
            ),
        ),
        (
            "obj_duplicate_face.obj",
            Ok(|r| r.duplicate_faces_dropped == 2, 3, 1),
        ),
        (
            "obj_unreferenced.obj",
            Ok(|r| r.unreferenced_vertices_removed == 2, 3, 1),
        ),
        (
            "obj_groups_weld.obj",
            Ok(
                |r| r.welded_vertices == 2 && r.unreferenced_vertices_removed == 2,
                4,
                2,
            ),
        ),
        ("off_empty.off", Err(K::Empty, Some(Location::File))),
        ("off_bad_header.off", Err(K::Syntax, line(1))),
        ("off_4d.off", Err(K::Unsupported, line(1))),
        ("off_bad_counts.off", Err(K::Syntax, line(2))),
        ("off_missing_vertices.off", Err(K::CountMismatch, line(7))),
        ("off_missing_faces.off", Err(K::CountMismatch, line(6))),
        ("off_extra_faces.off", Err(K::CountMismatch, line(7))),
        (
            "off_index_out_of_range.off",
            Err(K::IndexOutOfRange, line(6)),
        ),
        ("off_negative_index.off", Err(K::IndexOutOfRange, line(6))),
        ("off_nan.off", Err(K::NonFinite, line(4))),
        ("off_short_face.off", Err(K::Syntax, line(6))),
        (
            "off_zero_area.off",
            Ok(
                |r| r.zero_area_faces_dropped == 1 && r.unreferenced_vertices_removed == 1,
                3,
                1,
            ),
        ),
        (
            "off_two_vertex_face.off",
            Ok(|r| r.short_faces_dropped == 1, 3, 1),
        ),
        (
            "off_modelnet_quirk_quad.off",
            Ok(|r| r.polygons_triangulated == 1, 4, 2),
        ),
        ("ply_empty.ply", Err(K::Empty, Some(Location::File))),
        (
            "ply_no_end_header.ply",
            Err(K::Truncated, Some(Location::Header)),
        ),
        ("ply_bad_format.ply", Err(K::Syntax, line(2))),
        (
            "ply_no_face_element.ply",
            Err(K::NoFaces, Some(Location::Header)),
        ),
        (
            "ply_ascii_index_out_of_range.ply",
            Err(K::IndexOutOfRange, line(13)),
        ),
        ("ply_ascii_nan.ply", Err(K::NonFinite, line(11))),
        (
            "ply_ascii_missing_face.ply",
            Err(K::CountMismatch, line(13)),
        ),
        (
            "ply_ascii_missing_z.ply",
            Err(K::Syntax, Some(Location::Header)),
        ),
        (
            "ply_binary_le_truncated.ply",
            Err(K::Truncated, elem("face", 1)),
        ),
        (
            "ply_binary_le_duplicate.ply",
            Ok(|r| r.duplicate_faces_dropped == 1, 4, 2),
        ),
        (
            "ply_binary_be_repeated.ply",
            Ok(
                |r| r.repeated_index_faces_dropped == 1 && r.unreferenced_vertices_removed == 1,
                3,
                1,
            ),
        ),
        (
            "ply_binary_be_out_of_range.ply",
            Err(K::IndexOutOfRange, elem("face", 0)),
        ),
        (
            "ply_binary_le_quad.ply",
            Ok(|r| r.polygons_triangulated == 1, 4, 2),
        ),
        ("stl_empty.stl", Err(K::Empty, Some(Location::File))),
        ("stl_ascii_nan.stl", Err(K::NonFinite, line(6))),
        ("stl_ascii_unterminated.stl", Err(K::Truncated, line(5))),
        ("stl_ascii_bad_keyword.stl", Err(K::Syntax, line(5))),
        ("stl_ascii_weld.stl", Ok(|r| r.welded_vertices == 2, 4, 2)),
        (
            "stl_ascii_only_degenerate.stl",
            Err(K::NoFaces, Some(Location::File)),
        ),
        (
            "stl_binary_truncated.stl",
            Err(K::Truncated, elem("facet", 1)),
        ),
        (
            "stl_binary_short_header.stl",
            Err(K::Truncated, Some(Location::Header)),
        ),
        (
            "stl_binary_zero_area.stl",
            Ok(
                |r| r.zero_area_faces_dropped == 1 && r.welded_vertices == 2,
                3,
                1,
            ),
        ),
        ("stl_binary_inf.stl", Err(K::NonFinite, elem("facet", 0))),
        (
            "stl_binary_weld_tetra.stl",
            Ok(|r| r.welded_vertices == 8, 4, 4),
        ),
        (
            "unknown_format.dat",
            Err(K::UnknownFormat, Some(Location::File)),
        ),
        ("xyz_short_line.xyz", Err(K::Syntax, line(2))),
        ("xyz_nan.xyz", Err(K::NonFinite, line(3))),
        ("xyz_cloud.xyz", Err(K::NoFaces, Some(Location::File))),
    ]
}

fn dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/bad"))
}

#[test]
fn every_corpus_file_gives_its_expected_result() {
    let mut failures = Vec::new();
    for (name, expect) in cases() {
        let path = dir().join(name);
        assert!(path.is_file(), "corpus file missing: {}", path.display());
        match (load(&path), expect) {
            (Result::Err(e), Err(kind, at)) => {
                let msg = e.to_string();
                if e.kind() != kind || (at.is_some() && e.location() != at.as_ref()) {
                    failures.push(format!(
                        "{name}: expected {kind:?} at {at:?}, got {:?}: {msg}",
                        e.kind()
                    ));
                }
                if !msg.contains(name) {
                    failures.push(format!("{name}: message does not name the file: {msg}"));
                }
                if let Some(at) = e.location().filter(|&l| *l != Location::File) {
                    if !msg.contains(&at.to_string()) {
                        failures.push(format!("{name}: message does not say where ({at}): {msg}"));
                    }
                }
            }
            (Result::Ok((m, r)), Ok(check, v, f)) => {
                if !check(&r.repairs) || (m.vertex_count(), m.face_count()) != (v, f) {
                    failures.push(format!(
                        "{name}: repairs {:?}, V/F {}/{} (want {v}/{f})",
                        r.repairs,
                        m.vertex_count(),
                        m.face_count()
                    ));
                }
            }
            (Result::Err(e), Ok(..)) => {
                failures.push(format!("{name}: expected to load, got: {e}"))
            }
            (Result::Ok((m, r)), Err(kind, _)) => failures.push(format!(
                "{name}: expected {kind:?}, loaded {} V {} F, repairs {:?}",
                m.vertex_count(),
                m.face_count(),
                r.repairs
            )),
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn every_file_in_the_corpus_is_listed() {
    let listed: Vec<&str> = cases().iter().map(|c| c.0).collect();
    assert!(listed.len() >= 25);
    for e in std::fs::read_dir(dir()).unwrap() {
        let name = e.unwrap().file_name().into_string().unwrap();
        if name.ends_with(".py") {
            continue;
        }
        assert!(listed.contains(&name.as_str()), "{name} has no expectation");
    }
}

#[test]
fn sniffing_reads_a_file_without_extension() {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("noext");
    std::fs::copy(dir().join("off_modelnet_quirk_quad.off"), &p).unwrap();
    let (m, r) = load(&p).unwrap();
    assert_eq!(m.face_count(), 2);
    assert_eq!(r.format, Some(heatseek_mesh::Format::Off));
}
