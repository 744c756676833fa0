//! The container format on its own: header checks, corruption, atomic writes.

use heatseek_index::format::{decode, encode, write_atomic, Fault, FormatError, Kind, HEADER_LEN};
use proptest::prelude::*;
use serde::{Deserialize, Serialize};

const KIND: Kind = Kind {
    magic: *b"HSXTEST0",
    version: 3,
    oldest: 2,
    what: "test file",
};

#[derive(Debug, PartialEq, Serialize, Deserialize)]
struct Body {
    name: String,
    values: Vec<f32>,
    nested: Vec<(u32, String)>,
}

fn body() -> Body {
    Body {
        name: "library".into(),
        values: (0..100).map(|i| i as f32 * 0.25).collect(),
        nested: (0..10).map(|i| (i, format!("shape-{i}"))).collect(),
    }
}

#[test]
fn round_trip() {
    let bytes = encode(&KIND, &body()).unwrap();
    assert_eq!(&bytes[..8], b"HSXTEST0");
    let (b, v): (Body, u32) = decode(&KIND, &bytes).unwrap();
    assert_eq!(b, body());
    assert_eq!(v, 3);
}

#[test]
fn every_truncation_is_refused_as_truncated() {
    let bytes = encode(&KIND, &body()).unwrap();
    for cut in 0..bytes.len() {
        let r = decode::<Body>(&KIND, &bytes[..cut]);
        assert!(
            matches!(r, Err(FormatError::Truncated { .. })),
            "cut at {cut}: {r:?}"
        );
    }
}

#[test]
fn a_header_announcing_the_largest_body_is_truncated_not_an_overflow() {
    // Body length 2⁶⁴ − 7 (a fuzz finding): the expected length saturates at 2⁶⁴ − 1
    // instead of wrapping past zero (or panicking with overflow checks).
    let mut bytes = encode(&KIND, &body()).unwrap();
    bytes[12..20].copy_from_slice(&(u64::MAX - 6).to_le_bytes());
    match decode::<Body>(&KIND, &bytes) {
        Err(FormatError::Truncated { expected, found }) => {
            assert_eq!(expected, u64::MAX);
            assert_eq!(found, bytes.len() as u64);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn wrong_magic_newer_and_older_versions_have_their_own_errors() {
    let bytes = encode(&KIND, &body()).unwrap();
    let mut m = bytes.clone();
    m[0] = b'X';
    let e = decode::<Body>(&KIND, &m).unwrap_err();
    assert!(matches!(e, FormatError::WrongMagic { .. }));
    assert!(e.to_string().contains("not a test file"), "{e}");

    let other = Kind { version: 4, ..KIND };
    let newer = encode(&other, &body()).unwrap();
    let e = decode::<Body>(&KIND, &newer).unwrap_err();
    assert_eq!(
        e,
        FormatError::NewerVersion {
            found: 4,
            supported: 3
        }
    );
    assert!(e.to_string().contains("newer"), "{e}");

    let old = encode(&Kind { version: 1, ..KIND }, &body()).unwrap();
    assert!(matches!(
        decode::<Body>(&KIND, &old),
        Err(FormatError::OlderVersion { found: 1, .. })
    ));

    let mut extra = bytes.clone();
    extra.push(0);
    assert_eq!(
        decode::<Body>(&KIND, &extra).unwrap_err(),
        FormatError::TrailingBytes { extra: 1 }
    );

    let mut flip = bytes.clone();
    let last = flip.len() - 1;
    flip[last] ^= 0x40;
    let e = decode::<Body>(&KIND, &flip).unwrap_err();
    assert!(matches!(e, FormatError::Checksum { .. }));
    assert!(e.to_string().contains("corrupted"), "{e}");

    // Not our file at all.
    assert!(matches!(
        decode::<Body>(&KIND, b"solid cube\nfacet normal"),
        Err(FormatError::WrongMagic { .. })
    ));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]
    /// Any change of any byte (one to three flips) is an error, never a panic or a silently
    /// different value.
    #[test]
    fn byte_flips_are_refused(flips in prop::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 1..4)) {
        let bytes = encode(&KIND, &body()).unwrap();
        let mut b = bytes.clone();
        for (i, x) in &flips {
            let at = i.index(b.len());
            b[at] ^= x;
        }
        if b != bytes {
            prop_assert!(decode::<Body>(&KIND, &b).is_err());
        }
    }

    /// Truncation plus garbage appended, or random bytes after a valid header: errors only.
    #[test]
    fn random_tails_are_refused(cut in 0usize..2000, tail in prop::collection::vec(any::<u8>(), 0..64)) {
        let bytes = encode(&KIND, &body()).unwrap();
        let cut = cut.min(bytes.len());
        let mut b = bytes[..cut].to_vec();
        b.extend_from_slice(&tail);
        if b != bytes {
            prop_assert!(decode::<Body>(&KIND, &b).is_err());
        }
    }
}

#[test]
fn interrupted_write_leaves_the_previous_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lib.hsx");
    let old = encode(&KIND, &body()).unwrap();
    write_atomic(&path, &old, Fault::default()).unwrap();
    let mut newer_body = body();
    newer_body.name = "changed".into();
    let new = encode(&KIND, &newer_body).unwrap();
    for after in [0, 1, HEADER_LEN, new.len() / 2, new.len() - 1] {
        let r = write_atomic(
            &path,
            &new,
            Fault {
                after_bytes: Some(after),
            },
        );
        assert!(r.is_err(), "fault after {after} must fail");
        assert_eq!(std::fs::read(&path).unwrap(), old, "fault after {after}");
        // No temporary file left behind.
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "{names:?}");
    }
    write_atomic(&path, &new, Fault::default()).unwrap();
    let (b, _): (Body, u32) = decode(&KIND, &std::fs::read(&path).unwrap()).unwrap();
    assert_eq!(b, newer_body);
}
