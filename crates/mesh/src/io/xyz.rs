//! `.xyz` reader: a point cloud as text, one point per line as whitespace-separated
//! `x y z`; further columns (normals, colours, intensity) are ignored; `#` starts a
//! comment; blank lines are skipped. Errors name the line.

use super::text::{parse_xyz, strip_comment, tokens, Lines};
use super::RawRead;
use crate::error::{Location, MeshError, Problem};
use crate::TriMesh;

/// Reads an `.xyz` file from bytes (always a point cloud: no faces).
pub(crate) fn read(data: &[u8]) -> Result<RawRead, MeshError> {
    let mut positions: Vec<[f64; 3]> = Vec::with_capacity(data.len() / 24);
    for (n, line) in Lines::new(data) {
        let line = strip_comment(line);
        if line.is_empty() {
            continue;
        }
        positions.push(parse_xyz(&mut tokens(line), n, "point line")?);
    }
    if positions.is_empty() {
        return Err(MeshError::at(Location::File, Problem::Empty));
    }
    Ok(RawRead {
        mesh: TriMesh::new(positions, Vec::new()),
        point_cloud: true,
        ..Default::default()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_comments_and_errors() {
        let r = read(b"# a cloud\n1 2 3 0 0 1\n\n  4 5 6 # tail\n7\t8\t9\n").unwrap();
        assert!(r.point_cloud);
        assert_eq!(r.mesh.positions, [[1., 2., 3.], [4., 5., 6.], [7., 8., 9.]]);
        let e = read(b"1 2 3\n1 2\n").unwrap_err().to_string();
        assert_eq!(
            e,
            "<bytes>: line 2: point line has fewer than 3 coordinates"
        );
        let e = read(b"1 2 3\n1 nan 2\n").unwrap_err().to_string();
        assert_eq!(e, "<bytes>: line 2: coordinate is NaN or infinite");
        let e = read(b"1 2 3\n1,2,3\n").unwrap_err().to_string();
        assert!(e.starts_with("<bytes>: line 2: bad coordinate"), "{e}");
        let e = read(b"# nothing\n\n").unwrap_err().to_string();
        assert_eq!(e, "<bytes>: the file is empty");
    }
}
