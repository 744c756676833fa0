//! Thumbnails: a small software rasteriser (orthographic view from a fixed oblique
//! direction, z-buffer, two-light Lambert shading, 2×2 supersampling) and a PNG encoder.
//! Shapes are seen from above-front-right, with their largest extent across the picture.

use heatseek_mesh::TriMesh;

/// Thumbnail side in pixels.
pub const SIZE: usize = 128;

const BACKGROUND: [f32; 3] = [0.96, 0.96, 0.97];
const BASE: [f32; 3] = [0.45, 0.62, 0.86];

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn normalise(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt();
    if n > 0.0 && n.is_finite() {
        [a[0] / n, a[1] / n, a[2] / n]
    } else {
        [0.0, 0.0, 1.0]
    }
}

/// The view: camera axes (right, up, towards the viewer) for a shape, chosen so the
/// bounding box's longest side runs across the picture and the view is oblique (30° of
/// azimuth, 20° of elevation) with the shortest side roughly up-down in depth.
fn camera(mesh: &TriMesh) -> [[f64; 3]; 3] {
    let (lo, hi) = bounds(mesh);
    let ext = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| ext[b].total_cmp(&ext[a]));
    // World axes: longest → x', middle → y' (up), shortest → z' (depth).
    let axis = |i: usize| {
        let mut v = [0.0; 3];
        v[order[i]] = 1.0;
        v
    };
    let (ax, ay, az) = (axis(0), axis(1), axis(2));
    let (az_r, el_r) = (30f64.to_radians(), 20f64.to_radians());
    // Rotate about y' by azimuth, then tilt by elevation.
    let dir = |x: f64, y: f64, z: f64| {
        [
            ax[0] * x + ay[0] * y + az[0] * z,
            ax[1] * x + ay[1] * y + az[1] * z,
            ax[2] * x + ay[2] * y + az[2] * z,
        ]
    };
    let towards = dir(az_r.sin() * el_r.cos(), el_r.sin(), az_r.cos() * el_r.cos());
    let right = normalise(cross(ay, towards));
    let up = normalise(cross(towards, right));
    [right, up, normalise(towards)]
}

fn bounds(mesh: &TriMesh) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in &mesh.positions {
        for ((l, h), &c) in lo.iter_mut().zip(hi.iter_mut()).zip(p) {
            if c.is_finite() {
                *l = l.min(c);
                *h = h.max(c);
            }
        }
    }
    for (l, h) in lo.iter_mut().zip(hi.iter_mut()) {
        if *l > *h {
            *l = 0.0;
            *h = 0.0;
        }
    }
    (lo, hi)
}

/// Renders `mesh` into `size`×`size` RGB pixels (row-major, 3 bytes each).
pub fn render(mesh: &TriMesh, size: usize) -> Vec<u8> {
    let ss = 2usize;
    let n = size * ss;
    let [right, up, towards] = camera(mesh);
    // Project: screen x along right, y along up (down in pixels), depth along towards.
    let proj: Vec<[f64; 3]> = mesh
        .positions
        .iter()
        .map(|&p| [dot(p, right), dot(p, up), dot(p, towards)])
        .collect();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in &proj {
        if p.iter().all(|c| c.is_finite()) {
            for ((l, h), &c) in lo.iter_mut().zip(hi.iter_mut()).zip(&p[..2]) {
                *l = l.min(c);
                *h = h.max(c);
            }
        }
    }
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let scale = if span > 0.0 && span.is_finite() {
        (n as f64) * 0.9 / span
    } else {
        1.0
    };
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let half = n as f64 / 2.0;
    let screen: Vec<[f64; 3]> = proj
        .iter()
        .map(|p| {
            [
                half + (p[0] - centre[0]) * scale,
                half - (p[1] - centre[1]) * scale,
                p[2],
            ]
        })
        .collect();
    let key = normalise([-0.4, 0.6, 0.7]); // in camera coordinates (right, up, towards)
    let fill = normalise([0.6, -0.2, 0.5]);
    let mut depth = vec![f64::NEG_INFINITY; n * n];
    let mut colour = vec![BACKGROUND; n * n];
    for f in &mesh.faces {
        let idx = [f[0] as usize, f[1] as usize, f[2] as usize];
        if idx.iter().any(|&i| i >= screen.len()) {
            continue;
        }
        let [a, b, c] = [screen[idx[0]], screen[idx[1]], screen[idx[2]]];
        if [a, b, c].iter().flatten().any(|v| !v.is_finite()) {
            continue;
        }
        // Normal in camera coordinates, facing the viewer (two-sided).
        let pa = proj[idx[0]];
        let nrm = normalise(cross(sub(proj[idx[1]], pa), sub(proj[idx[2]], pa)));
        let nrm = if nrm[2] < 0.0 {
            [-nrm[0], -nrm[1], -nrm[2]]
        } else {
            nrm
        };
        let light = 0.25 + 0.65 * dot(nrm, key).max(0.0) + 0.25 * dot(nrm, fill).max(0.0);
        let shade = [
            (BASE[0] as f64 * light).min(1.0) as f32,
            (BASE[1] as f64 * light).min(1.0) as f32,
            (BASE[2] as f64 * light).min(1.0) as f32,
        ];
        let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        if area.abs() < 1e-12 {
            continue;
        }
        let x0 = a[0].min(b[0]).min(c[0]).floor().max(0.0) as usize;
        let x1 = (a[0].max(b[0]).max(c[0]).ceil() as isize).clamp(0, n as isize - 1) as usize;
        let y0 = a[1].min(b[1]).min(c[1]).floor().max(0.0) as usize;
        let y1 = (a[1].max(b[1]).max(c[1]).ceil() as isize).clamp(0, n as isize - 1) as usize;
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                let w0 = ((b[0] - px) * (c[1] - py) - (b[1] - py) * (c[0] - px)) / area;
                let w1 = ((c[0] - px) * (a[1] - py) - (c[1] - py) * (a[0] - px)) / area;
                let w2 = 1.0 - w0 - w1;
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                let z = w0 * a[2] + w1 * b[2] + w2 * c[2];
                let i = y * n + x;
                if z > depth[i] {
                    depth[i] = z;
                    colour[i] = shade;
                }
            }
        }
    }
    let mut out = Vec::with_capacity(size * size * 3);
    for y in 0..size {
        for x in 0..size {
            let mut acc = [0f32; 3];
            for dy in 0..ss {
                for dx in 0..ss {
                    let c = colour[(y * ss + dy) * n + x * ss + dx];
                    for (a, c) in acc.iter_mut().zip(c) {
                        *a += c;
                    }
                }
            }
            for a in acc {
                out.push((a / (ss * ss) as f32 * 255.0).round().clamp(0.0, 255.0) as u8);
            }
        }
    }
    out
}

/// Encodes RGB pixels as a PNG.
pub fn png(rgb: &[u8], size: usize) -> Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, size as u32, size as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header()?;
        w.write_image_data(rgb)?;
    }
    Ok(out)
}

/// The thumbnail of `mesh` as PNG bytes.
pub fn thumbnail(mesh: &TriMesh) -> Result<Vec<u8>, png::EncodingError> {
    png(&render(mesh, SIZE), SIZE)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube() -> TriMesh {
        let p = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [1.0, 1.0, 1.0],
            [0.0, 1.0, 1.0],
        ];
        let f = vec![
            [0, 2, 1],
            [0, 3, 2],
            [4, 5, 6],
            [4, 6, 7],
            [0, 1, 5],
            [0, 5, 4],
            [2, 3, 7],
            [2, 7, 6],
            [1, 2, 6],
            [1, 6, 5],
            [0, 4, 7],
            [0, 7, 3],
        ];
        TriMesh::new(p, f)
    }

    #[test]
    fn a_cube_fills_the_middle_and_leaves_the_corners() {
        let px = render(&cube(), SIZE);
        assert_eq!(px.len(), SIZE * SIZE * 3);
        let at = |x: usize, y: usize| &px[(y * SIZE + x) * 3..(y * SIZE + x) * 3 + 3];
        let bg: Vec<u8> = BACKGROUND
            .iter()
            .map(|c| (c * 255.0).round() as u8)
            .collect();
        assert_eq!(at(0, 0), &bg[..], "corner is background");
        assert_ne!(at(64, 64), &bg[..], "centre is the shape");
        // At least three shades of the faces are visible (three faces of a cube).
        let mut shades: Vec<&[u8]> = (0..SIZE)
            .flat_map(|y| (0..SIZE).map(move |x| (x, y)))
            .map(|(x, y)| at(x, y))
            .filter(|c| *c != &bg[..])
            .collect();
        shades.sort();
        shades.dedup();
        assert!(shades.len() >= 3, "{} shades", shades.len());
        let png = thumbnail(&cube()).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }

    #[test]
    fn degenerate_meshes_render_without_panicking() {
        for m in [
            TriMesh::default(),
            TriMesh::new(vec![[f64::NAN, 0.0, 0.0]; 3], vec![[0, 1, 2]]),
            TriMesh::new(vec![[1.0, 1.0, 1.0]; 3], vec![[0, 1, 2], [0, 1, 7]]),
            TriMesh::new(
                vec![[0.0; 3], [1e300, 0.0, 0.0], [0.0, 1e300, 0.0]],
                vec![[0, 1, 2]],
            ),
        ] {
            assert_eq!(render(&m, 16).len(), 16 * 16 * 3);
        }
    }
}
