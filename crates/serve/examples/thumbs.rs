//! Renders the thumbnail of every mesh under a folder into one contact sheet (PNG), to
//! look at them: `cargo run --release -p heatseek-serve --example thumbs -- index sheet.png`.

use std::path::{Path, PathBuf};

use heatseek_serve::thumbs::{png, render, SIZE};

fn meshes(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            meshes(&p, out);
        } else if heatseek_mesh::Format::from_extension(&p).is_some() {
            out.push(p);
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (dir, out) = match args.as_slice() {
        [d, o] => (PathBuf::from(d), PathBuf::from(o)),
        _ => {
            eprintln!("usage: thumbs DIR SHEET.png");
            std::process::exit(2);
        }
    };
    let mut files = Vec::new();
    meshes(&dir, &mut files);
    let cols = 6usize;
    let rows = files.len().div_ceil(cols).max(1);
    let (w, h) = (cols * SIZE, rows * SIZE);
    let mut sheet = vec![255u8; w * h * 3];
    for (i, f) in files.iter().enumerate() {
        let (mesh, _) = match heatseek_mesh::load(f) {
            Ok(m) => m,
            Err(e) => {
                eprintln!("skip {e}");
                continue;
            }
        };
        let px = render(&mesh, SIZE);
        let (cx, cy) = ((i % cols) * SIZE, (i / cols) * SIZE);
        for y in 0..SIZE {
            let src = &px[y * SIZE * 3..(y + 1) * SIZE * 3];
            let at = ((cy + y) * w + cx) * 3;
            sheet[at..at + SIZE * 3].copy_from_slice(src);
        }
        println!("{i:3}  {}", f.display());
    }
    // png() encodes squares; write a w × h sheet with the encoder directly.
    let _ = png;
    let file = std::fs::File::create(&out).unwrap();
    let mut enc = ::png::Encoder::new(std::io::BufWriter::new(file), w as u32, h as u32);
    enc.set_color(::png::ColorType::Rgb);
    enc.set_depth(::png::BitDepth::Eight);
    enc.write_header()
        .unwrap()
        .write_image_data(&sheet)
        .unwrap();
    println!("wrote {}", out.display());
}
