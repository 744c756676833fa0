//! The vocabulary sample: a deterministic area-weighted reservoir of descriptor rows over
//! the whole library (whatever order shapes arrive in), and the words trained from it.

use std::collections::BinaryHeap;
use std::sync::Mutex;

use heatseek_descriptor::Descriptors;
use heatseek_index::{IndexParams, Vocabulary};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::IngestError;

/// Deterministic area-weighted reservoir (Efraimidis–Spirakis, key = ln(u)/w, largest
/// keys kept) over all shapes; ties broken by (shape, vertex). Its content does not
/// depend on the order shapes arrive in.
pub(crate) struct Reservoir {
    cap: usize,
    // Min-heap on key: the smallest kept key is at the top.
    heap: BinaryHeap<std::cmp::Reverse<SampleItem>>,
}

/// One candidate row of the vocabulary sample: its key, (shape id, vertex) and the row.
/// Opaque; it only travels between [`Sample`]s.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SampleItem {
    key: f64,
    shape: u32,
    vertex: u32,
    row: Vec<f32>,
}

impl PartialEq for SampleItem {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == std::cmp::Ordering::Equal
    }
}
impl Eq for SampleItem {}
impl PartialOrd for SampleItem {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for SampleItem {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        // Larger key is better; on ties, the earlier (shape, vertex) is better.
        self.key
            .total_cmp(&o.key)
            .then_with(|| o.shape.cmp(&self.shape))
            .then_with(|| o.vertex.cmp(&self.vertex))
    }
}

/// The samples of pass 1: SI-HKS rows, and local-signature rows for the local words
/// (each a deterministic weighted reservoir of at most `sample_cap` rows). Its content
/// does not depend on the order shapes are offered in, so the sample of a set of shapes
/// is the [`Sample::add`] of the samples of any partition of it.
pub struct Sample {
    pub(crate) sihks: Mutex<Reservoir>,
    pub(crate) local: Mutex<Reservoir>,
}

/// A [`Sample`]'s rows as plain data (to send it to another process).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct SampleRows {
    sihks: Vec<SampleItem>,
    local: Vec<SampleItem>,
}

impl SampleRows {
    /// Rows held (SI-HKS, local).
    pub fn len(&self) -> (usize, usize) {
        (self.sihks.len(), self.local.len())
    }

    /// True when there is no row at all.
    pub fn is_empty(&self) -> bool {
        self.sihks.is_empty() && self.local.is_empty()
    }
}

impl Sample {
    /// An empty sample keeping at most `cap` rows of each kind.
    pub fn new(cap: usize) -> Self {
        Self {
            sihks: Mutex::new(Reservoir::new(cap)),
            local: Mutex::new(Reservoir::new(cap)),
        }
    }

    /// Its rows.
    pub fn into_rows(self) -> SampleRows {
        let take = |r: Mutex<Reservoir>| -> Vec<SampleItem> {
            r.into_inner()
                .map(|r| r.heap.into_iter().map(|x| x.0).collect())
                .unwrap_or_default()
        };
        SampleRows {
            sihks: take(self.sihks),
            local: take(self.local),
        }
    }

    /// Offers another sample's rows: afterwards this is the sample of both shape sets
    /// (for disjoint sets of shape ids).
    pub fn add(&self, rows: SampleRows) {
        if let Ok(mut g) = self.sihks.lock() {
            g.offer(rows.sihks);
        }
        if let Ok(mut g) = self.local.lock() {
            g.offer(rows.local);
        }
    }
}

/// k-means words from one reservoir's sample (rows in (shape, vertex) order, whatever
/// order the threads offered them in), and the sample size.
pub(crate) fn train_words(
    reservoir: Mutex<Reservoir>,
    params: &IndexParams,
    standardise: bool,
) -> Result<(Vocabulary, usize), IngestError> {
    let mut sample: Vec<SampleItem> = reservoir
        .into_inner()
        .map(|r| r.heap.into_iter().map(|x| x.0).collect())
        .unwrap_or_default();
    sample.sort_by_key(|s| (s.shape, s.vertex));
    let dim = sample.first().map(|s| s.row.len()).unwrap_or(0);
    let rows: Vec<f32> = sample.iter().flat_map(|s| s.row.iter().copied()).collect();
    let taken = sample.len();
    drop(sample);
    let n = rows.len().checked_div(dim).unwrap_or(0);
    let train = if standardise {
        Vocabulary::train_standardised
    } else {
        Vocabulary::train
    };
    let words = train(
        &rows,
        dim.max(1),
        &vec![1.0; n],
        params.vocab_size,
        params.seed,
    )?;
    Ok((words, taken))
}

impl Reservoir {
    fn new(cap: usize) -> Self {
        Self {
            cap,
            heap: BinaryHeap::new(),
        }
    }

    pub(crate) fn offer(&mut self, items: Vec<SampleItem>) {
        for it in items {
            if self.heap.len() < self.cap {
                self.heap.push(std::cmp::Reverse(it));
            } else if let Some(top) = self.heap.peek() {
                if it > top.0 {
                    self.heap.pop();
                    self.heap.push(std::cmp::Reverse(it));
                }
            }
        }
    }
}

/// A shape's candidate sample rows: keys from a ChaCha8 stream seeded by the index seed
/// and the file's content hash, weights = vertex area / shape area.
pub(crate) fn sample_rows(
    desc: &Descriptors,
    shape: u32,
    hash: &[u8; 32],
    seed: u64,
    cap: usize,
) -> Vec<SampleItem> {
    let valid = |v: usize| desc.valid.get(v).copied().unwrap_or(true);
    let total: f64 = (0..desc.len())
        .filter(|v| valid(*v))
        .map(|v| desc.vertex_area[v])
        .filter(|a| a.is_finite() && *a > 0.0)
        .sum();
    if (total.is_nan() || total <= 0.0) || cap == 0 {
        return Vec::new();
    }
    let mut s = [0u8; 8];
    s.copy_from_slice(&hash[..8]);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ u64::from_le_bytes(s));
    let mut items: Vec<SampleItem> = Vec::new();
    for v in 0..desc.len() {
        let u: f64 = rng.random::<f64>();
        let a = desc.vertex_area[v];
        if !(valid(v) && a.is_finite() && a > 0.0) {
            continue;
        }
        let row = desc.row(v);
        if row.iter().any(|x| !x.is_finite()) {
            continue;
        }
        let key = u.max(f64::MIN_POSITIVE).ln() / (a / total);
        items.push(SampleItem {
            key,
            shape,
            vertex: v as u32,
            row: row.to_vec(),
        });
    }
    // Only this shape's best `cap` can enter the global reservoir.
    if items.len() > cap {
        items.sort_by(|a, b| b.cmp(a));
        items.truncate(cap);
    }
    items
}
