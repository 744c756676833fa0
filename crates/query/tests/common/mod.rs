//! Helpers shared by the searcher's integration tests.

/// The searcher's hits `got` are the brute force's `want`: the same shapes in the same
/// order, each distance equal up to f32 summation order (1e-5). `context` names the case.
pub fn assert_same_hits(got: &[(u32, f32)], want: &[(u32, f32)], context: &str) {
    assert_eq!(got.len(), want.len(), "{context}: {got:?} vs {want:?}");
    for (g, w) in got.iter().zip(want) {
        assert_eq!(g.0, w.0, "{context}: {got:?} vs {want:?}");
        assert!((g.1 - w.1).abs() <= 1e-5, "{context}: {g:?} vs {w:?}");
    }
}
