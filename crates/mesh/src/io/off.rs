//! OFF reader (our own: existing crates reject large files and common header variants).
//!
//! Accepts `OFF`, `COFF`, `NOFF`, `CNOFF`, `STOFF` (and other `[ST][C][N]OFF` spellings)
//! headers; the ModelNet quirk where the counts share the header line (`OFF3 1 0` or
//! `OFF 3 1 0`); `#` comments and blank lines anywhere. Each vertex is one line (the first
//! three numbers are the position; colours, normals or texture coordinates after them are
//! ignored); each face is one line `n i_1 .. i_n [colour]`, fan-triangulated.

use super::text::{parse_i64, parse_usize, parse_xyz, show, strip_comment, tokens, Lines};
use super::RawRead;
use crate::error::{Location, MeshError, Problem};
use crate::TriMesh;

/// Reads an OFF file from bytes.
pub(crate) fn read(data: &[u8]) -> Result<RawRead, MeshError> {
    let mut lines = Lines::new(data).filter_map(|(n, l)| {
        let l = strip_comment(l);
        (!l.is_empty()).then_some((n, l))
    });
    let Some((hline, header)) = lines.next() else {
        return Err(MeshError::at(Location::File, Problem::Empty));
    };
    let mut htoks = tokens(header);
    let first = htoks.next().unwrap_or_default();
    let Some(kpos) = find_off_keyword(first) else {
        return Err(MeshError::syntax_line(
            hline,
            format!("expected an OFF header, found '{}'", show(first)),
        ));
    };
    let prefix = &first[..kpos];
    if prefix.contains(&b'4') || prefix.contains(&b'n') {
        return Err(MeshError::line(
            hline,
            Problem::Unsupported(format!("'{}' (not 3-D OFF)", show(first))),
        ));
    }
    // Counts: whatever follows "OFF" on the header line (ModelNet glues them on), then
    // the next lines until three numbers are found.
    let mut counts: Vec<(usize, &[u8])> = Vec::with_capacity(3);
    let glued = &first[kpos + 3..];
    if !glued.is_empty() {
        counts.push((hline, glued));
    }
    counts.extend(htoks.map(|t| (hline, t)));
    let mut count_line = hline;
    while counts.len() < 3 {
        let Some((n, l)) = lines.next() else {
            return Err(MeshError::line(
                count_line,
                Problem::Syntax("missing vertex/face/edge counts after the OFF header".into()),
            ));
        };
        count_line = n;
        counts.extend(tokens(l).map(|t| (n, t)));
    }
    let mut parsed = [0usize; 3];
    for (i, (n, t)) in counts.iter().take(3).enumerate() {
        parsed[i] = parse_usize(t).ok_or_else(|| {
            MeshError::syntax_line(*n, format!("bad count '{}' in the OFF header", show(t)))
        })?;
    }
    let [nv, nf, _ne] = parsed;
    // A header count is not trusted for allocation: each vertex needs at least 6 bytes.
    let mut positions = Vec::with_capacity(nv.min(data.len() / 6));
    let mut last_line = count_line;
    while positions.len() < nv {
        let Some((n, l)) = lines.next() else {
            return Err(MeshError::line(
                last_line,
                Problem::CountMismatch {
                    what: "vertices",
                    header: nv,
                    found: positions.len(),
                },
            ));
        };
        last_line = n;
        let mut t = tokens(l);
        let p = parse_xyz(&mut t, n, "vertex line")?;
        positions.push(p);
    }
    let mut faces = Vec::with_capacity(nf.min(data.len() / 4) * 2);
    let mut read = RawRead::default();
    let mut poly: Vec<u32> = Vec::new();
    for fi in 0..nf {
        let Some((n, l)) = lines.next() else {
            return Err(MeshError::line(
                last_line,
                Problem::CountMismatch {
                    what: "faces",
                    header: nf,
                    found: fi,
                },
            ));
        };
        last_line = n;
        let mut t = tokens(l);
        let ctok = t.next().unwrap_or_default();
        let k = parse_usize(ctok).ok_or_else(|| {
            MeshError::syntax_line(n, format!("bad face vertex count '{}'", show(ctok)))
        })?;
        poly.clear();
        for _ in 0..k {
            let tok = t.next().ok_or_else(|| {
                MeshError::syntax_line(n, format!("face says {k} vertices but lists fewer"))
            })?;
            let i = parse_i64(tok).ok_or_else(|| {
                MeshError::syntax_line(n, format!("bad vertex index '{}'", show(tok)))
            })?;
            if i < 0 || i as usize >= positions.len() {
                return Err(MeshError::line(
                    n,
                    Problem::IndexOutOfRange {
                        index: i,
                        vertices: positions.len(),
                    },
                ));
            }
            poly.push(i as u32);
        }
        super::fan(&poly, &mut faces, &mut read);
    }
    if let Some((n, _)) = lines.next() {
        // More lines than the header announced: the counts are wrong, or the file is
        // two files glued together; either way the mesh is not what the header says.
        let extra = 1 + lines.count();
        return Err(MeshError::line(
            n,
            Problem::CountMismatch {
                what: "faces",
                header: nf,
                found: nf + extra,
            },
        ));
    }
    read.mesh = TriMesh::new(positions, faces);
    // An OFF with 0 faces is how some tools write a point cloud.
    read.point_cloud = nf == 0;
    Ok(read)
}

/// Position of `OFF` in a header token such as `OFF`, `COFF`, `NOFF`, `STCNOFF`, `OFF3`;
/// `None` if the token is not an OFF keyword.
fn find_off_keyword(tok: &[u8]) -> Option<usize> {
    let pos = tok.windows(3).position(|w| w == b"OFF")?;
    let prefix_ok = tok[..pos]
        .iter()
        .all(|b| matches!(b, b'S' | b'T' | b'C' | b'N' | b'4' | b'n'));
    let rest_ok = tok[pos + 3..].iter().all(|b| b.is_ascii_digit());
    (prefix_ok && rest_ok).then_some(pos)
}
