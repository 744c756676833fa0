//! Describes one mesh several times (1 and 2 threads) and prints whether the eigenvalues
//! are bit-identical, plus a bit-hash of them: run it twice to see that they differ between
//! processes (~1e-14) though not within one (why ingest rounds stored bands).
fn main() {
    let p = std::env::args().nth(1).unwrap();
    let (m, _) = heatseek_mesh::load(p.as_ref()).unwrap();
    let params = heatseek_descriptor::Params::default();
    let s0 = heatseek_descriptor::spectrum(&m, &params.spectrum).unwrap();
    for threads in [1, 1, 2, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let s = pool.install(|| heatseek_descriptor::spectrum(&m, &params.spectrum).unwrap());
        let same = s.components[0].values == s0.components[0].values;
        let maxd = s.components[0]
            .values
            .iter()
            .zip(&s0.components[0].values)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        println!("threads {threads}: values identical {same}, max diff {maxd:e}");
    }
    let bits: u64 = s0.components[0]
        .values
        .iter()
        .fold(0u64, |h, v| h.rotate_left(5) ^ v.to_bits());
    let area: u64 = s0
        .vertex_area
        .iter()
        .fold(0u64, |h, v| h.rotate_left(5) ^ v.to_bits());
    let pos: u64 = m
        .positions
        .iter()
        .flatten()
        .fold(0u64, |h, v| h.rotate_left(5) ^ v.to_bits());
    println!(
        "value bits {bits:x} area bits {area:x} positions {pos:x} faces {}",
        m.faces.len()
    );
}
