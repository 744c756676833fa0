//! STL reader, ASCII and binary. STL stores every triangle with its own three corners;
//! exactly-equal positions are welded into shared vertices (by bit pattern, `-0.0` = `0.0`),
//! in order of first appearance.

use super::text::{parse_xyz, show, tokens, weld, Lines};
use super::RawRead;
use crate::error::{Location, MeshError, Problem};
use crate::TriMesh;

/// True when `data` is laid out as binary STL (84-byte header + 50 bytes per triangle)
/// or does not start with `solid` (a binary header may start with `solid`, so the size
/// is checked first).
pub(crate) fn is_binary(data: &[u8]) -> bool {
    if data.len() >= 84 {
        let n = u32::from_le_bytes([data[80], data[81], data[82], data[83]]) as u64;
        if 84 + 50 * n == data.len() as u64 {
            return true;
        }
    }
    // ASCII STL starts with `solid` and is text; binary headers sometimes start with
    // `solid` too, but their triangle data is not printable.
    let looks_text = data[..data.len().min(1024)]
        .iter()
        .all(|&b| b.is_ascii_graphic() || b.is_ascii_whitespace());
    !(data.trim_ascii_start().starts_with(b"solid") && looks_text)
}

/// Reads STL, choosing ASCII or binary by [`is_binary`].
pub(crate) fn read(data: &[u8]) -> Result<RawRead, MeshError> {
    if data.trim_ascii().is_empty() {
        return Err(MeshError::at(Location::File, Problem::Empty));
    }
    if is_binary(data) {
        read_binary(data)
    } else {
        read_ascii(data)
    }
}

fn read_binary(data: &[u8]) -> Result<RawRead, MeshError> {
    if data.len() < 84 {
        return Err(MeshError::at(
            Location::Header,
            Problem::Truncated(format!(
                "binary STL needs an 84-byte header, the file has {} bytes",
                data.len()
            )),
        ));
    }
    let n = u32::from_le_bytes([data[80], data[81], data[82], data[83]]) as usize;
    let body = &data[84..];
    let have = body.len() / 50;
    if have < n {
        return Err(MeshError::element(
            "facet",
            have,
            Problem::Truncated(format!(
                "header says {n} triangles, the data holds {have} (+{} bytes)",
                body.len() % 50
            )),
        ));
    }
    let mut corners = Vec::with_capacity(n * 3);
    for (t, rec) in body.chunks_exact(50).take(n).enumerate() {
        for c in 0..3 {
            let mut p = [0.0; 3];
            for (k, x) in p.iter_mut().enumerate() {
                let o = 12 + c * 12 + k * 4;
                *x = f32::from_le_bytes([rec[o], rec[o + 1], rec[o + 2], rec[o + 3]]) as f64;
                if !x.is_finite() {
                    return Err(MeshError::element("facet", t, Problem::NonFinite));
                }
            }
            corners.push(p);
        }
    }
    let mut read = RawRead::default();
    if body.len() > n * 50 {
        read.warnings.push(format!(
            "{} bytes after the {n} triangles ignored",
            body.len() - n * 50
        ));
    }
    let (positions, faces, welded) = weld(&corners);
    read.welded_vertices = welded;
    read.mesh = TriMesh::new(positions, faces);
    Ok(read)
}

fn read_ascii(data: &[u8]) -> Result<RawRead, MeshError> {
    let mut corners: Vec<[f64; 3]> = Vec::with_capacity(data.len() / 80);
    let mut read = RawRead::default();
    let mut facet: Vec<[f64; 3]> = Vec::with_capacity(3);
    let mut in_facet = false;
    let mut last = 0;
    for (n, line) in Lines::new(data) {
        last = n;
        let mut t = tokens(line);
        let Some(kw) = t.next() else { continue };
        match kw {
            b"solid" | b"endsolid" | b"outer" | b"endloop" => {}
            b"facet" => {
                if in_facet {
                    return Err(MeshError::syntax_line(n, "'facet' before 'endfacet'"));
                }
                in_facet = true;
                facet.clear();
            }
            b"vertex" => {
                if !in_facet {
                    return Err(MeshError::syntax_line(n, "'vertex' outside a facet"));
                }
                let p = parse_xyz(&mut t, n, "vertex")?;
                facet.push(p);
            }
            b"endfacet" => {
                if !in_facet {
                    return Err(MeshError::syntax_line(n, "'endfacet' without 'facet'"));
                }
                in_facet = false;
                match facet.len() {
                    3 => corners.extend_from_slice(&facet),
                    k if k > 3 => {
                        // Not standard, but seen: a polygon facet. Fan it.
                        for j in 1..k - 1 {
                            corners.extend_from_slice(&[facet[0], facet[j], facet[j + 1]]);
                        }
                        read.polygons_triangulated += 1;
                    }
                    _ => read.short_faces_dropped += 1,
                }
            }
            other => {
                return Err(MeshError::syntax_line(
                    n,
                    format!("unexpected '{}' in ASCII STL", show(other)),
                ))
            }
        }
    }
    if in_facet {
        return Err(MeshError::line(
            last,
            Problem::Truncated("file ends inside a facet".into()),
        ));
    }
    let (positions, faces, welded) = weld(&corners);
    read.welded_vertices = welded;
    read.mesh = TriMesh::new(positions, faces);
    Ok(read)
}
