//! heatseek-mesh on the real pose meshes: every file loads with its class's counts and
//! topology, the reference poses match the Python reference's `checks`
//! (tests/data/reference/*.json), and vertex order is the file's. On the bundled fixtures;
//! the `extra_*` tests check the 31 shared OBJ files and that the fixtures are exactly
//! their source (with `HEATSEEK_SHARED_DATA` only).

use std::path::{Path, PathBuf};

use heatseek_mesh::load;
use heatseek_suite::{fixtures, shared};

/// (class, vertices, faces, edges, boundary edges, boundary loops, Euler characteristic)
const CLASSES: [(&str, usize, usize, usize, usize, usize, i64); 3] = [
    ("cat", 7207, 14410, 21615, 0, 0, 2),
    ("lion", 5000, 9996, 14994, 0, 0, 2),
    ("horse", 8431, 16843, 25274, 19, 2, 0),
];

#[test]
fn fixture_poses_load_with_their_class_counts() {
    let files = fixtures().poses();
    assert_eq!(files.len(), 9);
    class_counts(files);
}

#[test]
fn extra_all_31_poses_load_with_their_class_counts() {
    let Some(shared) = shared() else { return };
    let files = shared.poses();
    assert_eq!(files.len(), 31);
    class_counts(files);
}

fn class_counts(files: Vec<PathBuf>) {
    for path in files {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let class = name.split('-').next().unwrap();
        let &(_, v, f, e, b, loops, chi) = CLASSES.iter().find(|c| c.0 == class).unwrap();
        let (m, r) = load(&path).unwrap_or_else(|err| panic!("{err}"));
        let x = &r.facts;
        assert_eq!((m.vertex_count(), m.face_count()), (v, f), "{name}");
        assert_eq!((x.vertices, x.faces, x.edges), (v, f, e), "{name}");
        assert_eq!((x.boundary_edges, x.boundary_loops), (b, loops), "{name}");
        assert_eq!(x.euler_characteristic, chi, "{name}");
        assert_eq!(x.closed, b == 0, "{name}");
        assert_eq!(
            (x.nonmanifold_edges, x.nonmanifold_vertices),
            (0, 0),
            "{name}"
        );
        assert_eq!(x.components, 1, "{name}");
        assert!(!r.repairs.changed(), "{name}: {:?}", r.repairs);
        assert!(x.min_face_area > 0.0 && x.total_area.is_finite(), "{name}");
    }
}

#[test]
fn reference_poses_match_the_python_checks() {
    for class in ["cat", "lion", "horse"] {
        let json = fixtures().reference(class);
        let text =
            std::fs::read_to_string(&json).unwrap_or_else(|e| panic!("{}: {e}", json.display()));
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let c = &v["checks"];
        let int = |k: &str| {
            c[k].as_u64()
                .unwrap_or_else(|| panic!("{class}: no check {k}")) as usize
        };
        let float = |k: &str| {
            c[k].as_f64()
                .unwrap_or_else(|| panic!("{class}: no check {k}"))
        };
        let (m, r) = load(&fixtures().pose(class, "reference")).unwrap_or_else(|e| panic!("{e}"));
        let x = &r.facts;
        let p = &r.repairs;
        assert_eq!(x.vertices, int("n_vertices"), "{class}");
        assert_eq!(x.faces, int("n_faces"), "{class}");
        assert_eq!(x.edges, int("n_edges"), "{class}");
        assert_eq!(
            x.euler_characteristic,
            c["euler_characteristic"].as_i64().unwrap(),
            "{class}"
        );
        assert_eq!(x.boundary_edges, int("boundary_edges"), "{class}");
        assert_eq!(x.nonmanifold_edges, int("nonmanifold_edges"), "{class}");
        assert_eq!(
            x.nonmanifold_vertices,
            int("nonmanifold_vertices"),
            "{class}"
        );
        assert_eq!(
            x.inconsistently_oriented_edges,
            int("inconsistently_oriented_edges"),
            "{class}"
        );
        assert_eq!(x.components, int("connected_components"), "{class}");
        assert_eq!(
            p.unreferenced_vertices_removed,
            int("unreferenced_vertices"),
            "{class}"
        );
        assert_eq!(p.duplicate_faces_dropped, int("duplicate_faces"), "{class}");
        assert_eq!(
            p.repeated_index_faces_dropped,
            int("repeated_index_faces"),
            "{class}"
        );
        assert_eq!(p.zero_area_faces_dropped, int("zero_area_faces"), "{class}");
        let close = |a: f64, b: f64, what: &str| {
            assert!(
                (a - b).abs() <= 1e-12 * b.abs().max(1e-300),
                "{class} {what}: {a} vs {b}"
            );
        };
        close(x.total_area, float("total_area"), "total_area");
        close(x.min_face_area, float("min_face_area"), "min_face_area");
        close(x.max_face_area, float("max_face_area"), "max_face_area");
        close(x.bbox_diagonal, float("bbox_diag"), "bbox_diag");
        let ext = c["bbox_extent"].as_array().unwrap();
        assert_eq!(ext.len(), 3, "{class}: bbox_extent");
        for (i, e) in ext.iter().enumerate() {
            close(
                x.bbox_max[i] - x.bbox_min[i],
                e.as_f64().unwrap(),
                "bbox_extent",
            );
        }
        assert_eq!(m.total_area(), x.total_area);
    }
}

/// OBJ vertex i is the i-th `v` line (the poses rely on it for correspondence), and the
/// poses of a class share connectivity.
fn vertex_order_is_the_files(obj: &Path, reference: &Path) {
    let text = std::fs::read_to_string(obj).unwrap();
    let file_positions: Vec<[f64; 3]> = text
        .lines()
        .filter_map(|l| l.strip_prefix("v "))
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|t| t.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        })
        .collect();
    let (m, _) = load(obj).unwrap();
    assert_eq!(m.positions, file_positions);
    let (reference, _) = load(reference).unwrap();
    assert_eq!(m.faces, reference.faces, "poses share connectivity");
}

/// On a fixture pose written out as OBJ (our writer prints the shortest text that parses
/// back to the same bits).
#[test]
fn vertex_order_is_the_obj_files() {
    let (m, _) = load(&fixtures().pose("horse", "02")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("horse-02.obj");
    heatseek_mesh::io::write(&obj, &m, heatseek_mesh::Format::Obj).unwrap();
    vertex_order_is_the_files(&obj, &fixtures().pose("horse", "reference"));
}

#[test]
fn extra_vertex_order_is_the_shared_obj_files() {
    let Some(shared) = shared() else { return };
    vertex_order_is_the_files(
        &shared.pose("horse", "03"),
        &shared.pose("horse", "reference"),
    );
}

/// The fixtures are their source: every bundled PLY has the shared OBJ's positions (bit
/// for bit) and faces, and every value in a trimmed reference JSON is the full one's.
#[test]
fn extra_fixtures_are_the_shared_meshes() {
    let Some(shared) = shared() else { return };
    let fx = fixtures();
    let files = fx.poses();
    assert_eq!(files.len(), 9);
    for ply in files {
        let class = ply.parent().unwrap().file_name().unwrap().to_str().unwrap();
        let stem = ply.file_stem().unwrap().to_str().unwrap();
        let name = stem.strip_prefix(&format!("{class}-")).unwrap();
        let (a, ra) = load(&ply).unwrap_or_else(|e| panic!("{e}"));
        let (b, rb) = load(&shared.pose(class, name)).unwrap_or_else(|e| panic!("{e}"));
        let bits = |m: &heatseek_mesh::TriMesh| -> Vec<[u64; 3]> {
            m.positions.iter().map(|p| p.map(f64::to_bits)).collect()
        };
        assert!(bits(&a) == bits(&b), "{stem}: positions differ");
        assert_eq!(a.faces, b.faces, "{stem}: faces differ");
        assert_eq!(ra.facts, rb.facts, "{stem}");
    }
    for class in ["cat", "horse", "lion"] {
        let read = |p: PathBuf| -> serde_json::Value {
            serde_json::from_str(&std::fs::read_to_string(&p).unwrap())
                .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        };
        let mut trimmed = read(fx.reference(class));
        trimmed.as_object_mut().unwrap().remove("source");
        let full = read(shared.reference(class));
        let mut values = 0;
        same_values(&trimmed, &full, class, &mut values);
        assert!(values > 1000, "{class}: only {values} values compared");
    }
}

/// Every leaf of `part` equals the leaf at the same place in `full`.
fn same_values(part: &serde_json::Value, full: &serde_json::Value, at: &str, n: &mut usize) {
    use serde_json::Value;
    match (part, full) {
        (Value::Object(p), Value::Object(f)) => {
            for (k, v) in p {
                let w = f
                    .get(k)
                    .unwrap_or_else(|| panic!("{at}/{k}: not in the source"));
                same_values(v, w, &format!("{at}/{k}"), n);
            }
        }
        (Value::Array(p), Value::Array(f)) => {
            assert_eq!(p.len(), f.len(), "{at}: length");
            for (i, (v, w)) in p.iter().zip(f).enumerate() {
                same_values(v, w, &format!("{at}/{i}"), n);
            }
        }
        _ => {
            assert_eq!(part, full, "{at}");
            *n += 1;
        }
    }
}
