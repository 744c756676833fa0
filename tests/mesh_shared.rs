//! heatseek-mesh on the 31 shared pose meshes: every file loads with its class's counts
//! and topology, the reference poses match the Python reference's `checks`
//! (../shared/data/reference/*.json), and vertex order is the file's.

use heatseek_mesh::load;
use heatseek_suite::{all_poses, pose, shared_data};

/// (class, vertices, faces, edges, boundary edges, boundary loops, Euler characteristic)
const CLASSES: [(&str, usize, usize, usize, usize, usize, i64); 3] = [
    ("cat", 7207, 14410, 21615, 0, 0, 2),
    ("lion", 5000, 9996, 14994, 0, 0, 2),
    ("horse", 8431, 16843, 25274, 19, 2, 0),
];

#[test]
fn all_31_poses_load_with_their_class_counts() {
    let files = all_poses();
    assert_eq!(files.len(), 31);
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
        let json = shared_data().join(format!("reference/{class}-reference.json"));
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
        let (m, r) = load(&pose(class, "reference")).unwrap_or_else(|e| panic!("{e}"));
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

#[test]
fn vertex_order_is_the_files() {
    // Vertex i of the mesh is the i-th `v` line: the poses rely on it for correspondence.
    let path = pose("horse", "03");
    let text = std::fs::read_to_string(&path).unwrap();
    let file_positions: Vec<[f64; 3]> = text
        .lines()
        .filter_map(|l| l.strip_prefix("v "))
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|t| t.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        })
        .collect();
    let (m, _) = load(&path).unwrap();
    assert_eq!(m.positions, file_positions);
    let (reference, _) = load(&pose("horse", "reference")).unwrap();
    assert_eq!(m.faces, reference.faces, "poses share connectivity");
}
