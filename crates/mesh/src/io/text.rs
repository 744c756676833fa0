//! Allocation-free helpers for the text formats: lines with numbers, whitespace tokens,
//! numbers parsed straight from byte slices.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// Lines of `data` with their 1-based numbers; `\n`, `\r\n` and lone `\r` are stripped
/// from the end of each line.
pub(crate) struct Lines<'a> {
    data: &'a [u8],
    pos: usize,
    line: usize,
}

impl<'a> Lines<'a> {
    pub(crate) fn new(data: &'a [u8]) -> Self {
        Lines {
            data,
            pos: 0,
            line: 0,
        }
    }

    /// Byte offset of the next unread line.
    pub(crate) fn offset(&self) -> usize {
        self.pos
    }

    /// Number of the last line returned (0 before the first).
    pub(crate) fn line_number(&self) -> usize {
        self.line
    }
}

impl<'a> Iterator for Lines<'a> {
    type Item = (usize, &'a [u8]);
    fn next(&mut self) -> Option<Self::Item> {
        if self.pos >= self.data.len() {
            return None;
        }
        let rest = &self.data[self.pos..];
        let (mut line, adv) = match rest.iter().position(|&b| b == b'\n') {
            Some(i) => (&rest[..i], i + 1),
            None => (rest, rest.len()),
        };
        if let [head @ .., b'\r'] = line {
            line = head;
        }
        self.pos += adv;
        self.line += 1;
        Some((self.line, line))
    }
}

/// Whitespace-separated tokens of one line.
pub(crate) fn tokens(line: &[u8]) -> impl Iterator<Item = &[u8]> {
    line.split(|b| b.is_ascii_whitespace())
        .filter(|t| !t.is_empty())
}

/// `line` up to the first `#` (comment), with whitespace trimmed at both ends.
pub(crate) fn strip_comment(line: &[u8]) -> &[u8] {
    let end = line.iter().position(|&b| b == b'#').unwrap_or(line.len());
    line[..end].trim_ascii()
}

/// A float from a token (what Rust's `f64::from_str` accepts, including `nan`/`inf`).
pub(crate) fn parse_f64(tok: &[u8]) -> Option<f64> {
    std::str::from_utf8(tok).ok()?.parse().ok()
}

/// Three finite coordinates from `t` (the next three tokens of line `n`); `what` names
/// the record in the "fewer than 3 coordinates" error (e.g. "'v' line").
pub(crate) fn parse_xyz<'a>(
    t: &mut impl Iterator<Item = &'a [u8]>,
    n: usize,
    what: &str,
) -> Result<[f64; 3], crate::error::MeshError> {
    use crate::error::{MeshError, Problem};
    let mut p = [0.0; 3];
    for x in p.iter_mut() {
        let tok = t.next().ok_or_else(|| {
            MeshError::syntax_line(n, format!("{what} has fewer than 3 coordinates"))
        })?;
        *x = parse_f64(tok)
            .ok_or_else(|| MeshError::syntax_line(n, format!("bad coordinate '{}'", show(tok))))?;
        if !x.is_finite() {
            return Err(MeshError::line(n, Problem::NonFinite));
        }
    }
    Ok(p)
}

/// A signed integer from a token.
pub(crate) fn parse_i64(tok: &[u8]) -> Option<i64> {
    std::str::from_utf8(tok).ok()?.parse().ok()
}

/// An unsigned count from a token.
pub(crate) fn parse_usize(tok: &[u8]) -> Option<usize> {
    std::str::from_utf8(tok).ok()?.parse().ok()
}

/// A short, printable rendering of a token for error messages.
pub(crate) fn show(tok: &[u8]) -> String {
    let s = String::from_utf8_lossy(&tok[..tok.len().min(40)]).into_owned();
    if tok.len() > 40 {
        s + "..."
    } else {
        s
    }
}

/// FxHash-style hasher: positions are hashed by bit pattern, many times per load; SipHash
/// would cost more than the parse.
#[derive(Default, Clone, Copy)]
pub(crate) struct FxHasher(u64);

impl Hasher for FxHasher {
    fn write(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(8) {
            let mut b = [0u8; 8];
            b[..chunk.len()].copy_from_slice(chunk);
            self.write_u64(u64::from_le_bytes(b));
        }
    }
    fn write_u64(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(5) ^ x).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    fn finish(&self) -> u64 {
        self.0
    }
}

/// Map from position bit patterns to vertex ids.
pub(crate) type BitsMap = HashMap<[u64; 3], u32, BuildHasherDefault<FxHasher>>;

/// The key of a position in a [`BitsMap`]: its bit pattern, with `-0.0` taken as `0.0`
/// so that equal positions weld.
pub(crate) fn bits(p: [f64; 3]) -> [u64; 3] {
    p.map(|x| if x == 0.0 { 0u64 } else { x.to_bits() })
}

/// Welds exactly-equal positions of a triangle soup: returns (positions, faces, number
/// of corners that joined an existing vertex).
pub(crate) fn weld(corners: &[[f64; 3]]) -> (Vec<[f64; 3]>, Vec<[u32; 3]>, usize) {
    let mut map = BitsMap::default();
    map.reserve(corners.len() / 4);
    let mut positions = Vec::with_capacity(corners.len() / 4);
    let mut ids = Vec::with_capacity(corners.len());
    for &p in corners {
        let id = *map.entry(bits(p)).or_insert_with(|| {
            positions.push(p);
            (positions.len() - 1) as u32
        });
        ids.push(id);
    }
    let faces = ids.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let welded = corners.len() - positions.len();
    (positions, faces, welded)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_strip_crlf_and_count() {
        let v: Vec<_> = Lines::new(b"a\r\nb\n\nc").collect();
        assert_eq!(
            v,
            vec![
                (1, &b"a"[..]),
                (2, &b"b"[..]),
                (3, &b""[..]),
                (4, &b"c"[..])
            ]
        );
    }

    #[test]
    fn weld_joins_negative_zero() {
        let (p, f, w) = weld(&[
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [-0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
        ]);
        assert_eq!(p.len(), 4);
        assert_eq!(f, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(w, 2);
    }
}
