//! The one `.npy` writer of the CLI (`heatseek spectrum --npy`, `heatseek describe`):
//! format 1.0, little-endian, C order, which `numpy.load` reads. `.npy` is an output
//! format of the command line, not of the libraries, so it lives here.

use std::path::Path;

use anyhow::Context;

/// Writes `data` (row-major, `shape`) as `<f4`.
pub fn write_f32(path: &Path, shape: &[usize], data: &[f32]) -> anyhow::Result<()> {
    let bytes: Vec<u8> = data.iter().flat_map(|x| x.to_le_bytes()).collect();
    write(path, "<f4", shape, &bytes)
}

/// Writes `data` (row-major, `shape`) as `<f8`.
pub fn write_f64(path: &Path, shape: &[usize], data: &[f64]) -> anyhow::Result<()> {
    let bytes: Vec<u8> = data.iter().flat_map(|x| x.to_le_bytes()).collect();
    write(path, "<f8", shape, &bytes)
}

/// Header for `descr` and `shape`, then the little-endian payload `data`.
fn write(path: &Path, descr: &str, shape: &[usize], data: &[u8]) -> anyhow::Result<()> {
    let shape_txt = match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut header =
        format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_txt}, }}");
    // magic (6) + version (2) + header length (2) + header, padded to 64 with a newline.
    let total = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - total % 64) % 64));
    header.push('\n');
    let mut buf = Vec::with_capacity(10 + header.len() + data.len());
    buf.extend_from_slice(b"\x93NUMPY\x01\x00");
    buf.extend_from_slice(&(header.len() as u16).to_le_bytes());
    buf.extend_from_slice(header.as_bytes());
    buf.extend_from_slice(data);
    std::fs::write(path, buf).with_context(|| format!("writing {}", path.display()))
}
