//! Writes the point-cloud Laplacian of an `.xyz` file as text (`mass` lines, then `i j w`
//! stiffness triplets), to compare with `robust_laplacian.point_cloud_laplacian`:
//! `cargo run --release -p heatseek-spectral --example cloud_dump -- cloud.xyz > lap.txt`.

fn main() {
    let path = std::env::args().nth(1).expect("usage: cloud_dump FILE.xyz");
    let text = std::fs::read_to_string(&path).expect("readable file");
    let pts: Vec<[f64; 3]> = text
        .lines()
        .filter(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .take(3)
                .map(|t| t.parse().expect("a number"))
                .collect();
            [v[0], v[1], v[2]]
        })
        .collect();
    let tris = heatseek_spectral::cloud::local_triangles(&pts, 30);
    eprintln!("{} points, {} local triangles", pts.len(), tris.len());
    if let Some(out) = std::env::args().nth(2) {
        let t: String = tris
            .iter()
            .map(|t| format!("{} {} {}\n", t[0], t[1], t[2]))
            .collect();
        std::fs::write(out, t).expect("writable triangle file");
    }
    let l = heatseek_spectral::cloud::cloud_laplacian(&pts, 30);
    println!("{}", l.mass.len());
    for m in &l.mass {
        println!("{m:e}");
    }
    for (w, (i, j)) in l.stiffness.iter() {
        println!("{i} {j} {w:e}");
    }
}
