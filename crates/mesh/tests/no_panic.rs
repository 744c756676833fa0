//! No panic on any input bytes: random bytes, and valid files with bytes flipped, cut,
//! inserted or duplicated, fed to every reader (and to the full load with repair). Each
//! must return Ok or Err.

use heatseek_mesh::io::{self, Format, PlyExtras};
use heatseek_mesh::{load_bytes, TriMesh};
use proptest::prelude::*;

const FORMATS: [Format; 4] = [Format::Obj, Format::Off, Format::Ply, Format::Stl];

fn seed_mesh() -> TriMesh {
    TriMesh::new(
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.5, 0.5, 0.5],
        ],
        vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2], [4, 1, 2]],
    )
}

/// Valid files of every flavour to mutate.
fn seeds() -> Vec<(Format, Vec<u8>)> {
    let m = seed_mesh();
    let mut out = Vec::new();
    for f in FORMATS {
        let mut b = Vec::new();
        io::write_to(&mut b, &m, f).unwrap();
        out.push((f, b));
    }
    let mut b = Vec::new();
    let q = [0.5f32; 5];
    let props = [("q", &q[..])];
    io::write_ply_to(
        &mut b,
        &m,
        &PlyExtras {
            colors: Some(&[[1, 2, 3]; 5]),
            properties: &props,
        },
        false,
    )
    .unwrap();
    out.push((Format::Ply, b));
    out.push((
        Format::Off,
        b"OFF5 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 0 1\n4 0 1 2 3\n3 0 1 4\n".to_vec(),
    ));
    out.push((
        Format::Stl,
        b"solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid\n".to_vec(),
    ));
    out.push((
        Format::Obj,
        b"o a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1/1 2//2 -1\ng b\nv 1 1 0\nf 2 4 3 1\n".to_vec(),
    ));
    out.push((
        Format::Ply,
        b"ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\nelement face 1\nproperty list uint short vertex_index\nend_header\n"
            .iter()
            .copied()
            .chain([0.0f64, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0].iter().flat_map(|x| x.to_be_bytes()))
            .chain([0, 0, 0, 3, 0, 0, 0, 1, 0, 2])
            .collect(),
    ));
    out
}

fn try_all(data: &[u8]) {
    for f in FORMATS {
        let _ = io::read_bytes(data, f);
        let _ = load_bytes(data, f);
    }
    let _ = Format::sniff(data);
}

#[derive(Debug, Clone)]
enum Mutation {
    Flip(usize, u8),
    Cut(usize),
    Insert(usize, Vec<u8>),
    Repeat(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::Flip(i, b)),
        any::<usize>().prop_map(Mutation::Cut),
        (
            any::<usize>(),
            prop::collection::vec(
                prop_oneof![
                    Just(b' '),
                    Just(b'\n'),
                    Just(b'-'),
                    Just(b'9'),
                    Just(b'/'),
                    Just(b'#'),
                    Just(b'.'),
                    Just(0xffu8),
                    Just(0u8),
                    any::<u8>()
                ],
                1..12
            )
        )
            .prop_map(|(i, v)| Mutation::Insert(i, v)),
        (any::<usize>(), 1usize..64).prop_map(|(i, n)| Mutation::Repeat(i, n)),
    ]
}

fn apply(mut d: Vec<u8>, ms: &[Mutation]) -> Vec<u8> {
    for m in ms {
        if d.is_empty() {
            break;
        }
        let n = d.len();
        match m {
            Mutation::Flip(i, b) => d[i % n] = *b,
            Mutation::Cut(i) => d.truncate(i % n),
            Mutation::Insert(i, v) => {
                let at = i % n;
                d.splice(at..at, v.iter().copied());
            }
            Mutation::Repeat(i, k) => {
                let at = i % n;
                let end = (at + k).min(n);
                let chunk = d[at..end].to_vec();
                d.splice(at..at, chunk);
            }
        }
    }
    d
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(data in prop::collection::vec(any::<u8>(), 0..600)) {
        try_all(&data);
    }

    #[test]
    fn random_bytes_with_a_valid_header_never_panic(
        which in 0usize..4,
        tail in prop::collection::vec(any::<u8>(), 0..400),
    ) {
        let heads: [&[u8]; 4] = [
            b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n",
            b"OFF\n3 1 0\n",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf ",
            b"solid x\nfacet normal 0 0 1\nouter loop\nvertex ",
        ];
        let mut d = heads[which].to_vec();
        d.extend_from_slice(&tail);
        try_all(&d);
    }

    #[test]
    fn mutated_valid_files_never_panic(
        seed in 0usize..9,
        ms in prop::collection::vec(mutation(), 1..6),
    ) {
        let seeds = seeds();
        let (_, data) = &seeds[seed % seeds.len()];
        try_all(&apply(data.clone(), &ms));
    }
}

#[test]
fn the_seeds_are_valid() {
    for (f, d) in seeds() {
        load_bytes(&d, f).unwrap_or_else(|e| panic!("{f}: {e}"));
    }
}

#[test]
fn huge_header_counts_do_not_allocate_or_panic() {
    let cases: [(Format, &[u8]); 4] = [
        (Format::Off, b"OFF\n4000000000 4000000000 0\n0 0 0\n"),
        (Format::Ply, b"ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\0\0\0\0"),
        (Format::Ply, b"ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uint int vertex_indices\nend_header\n\xff\xff\xff\xff"),
        (Format::Stl, b"01234567890123456789012345678901234567890123456789012345678901234567890123456789\xff\xff\xff\xff"),
    ];
    for (f, d) in cases {
        assert!(load_bytes(d, f).is_err(), "{f}");
    }
}
