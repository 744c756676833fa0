//! Compares two index files part by part (debugging determinism): which parameters,
//! words or bags differ, and by how much.
use heatseek_index::Index;
fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let x = Index::open(a[0].as_ref()).unwrap();
    let y = Index::open(a[1].as_ref()).unwrap();
    println!("params equal: {}", x.params == y.params);
    println!(
        "vocabulary equal: {} (sigma {} vs {})",
        x.vocabulary == y.vocabulary,
        x.vocabulary.sigma,
        y.vocabulary.sigma
    );
    for (s, t) in x.shapes.iter().zip(&y.shapes) {
        if s != t {
            let d: f32 = s.bag.iter().zip(&t.bag).map(|(p, q)| (p - q).abs()).sum();
            println!(
                "{}: bag L1 diff {d:e}, band {:?} vs {:?}",
                s.path, s.band, t.band
            );
        }
    }
}
