//! Changing an index that exists: shapes added or replaced with its vocabulary and
//! window (`heatseek add`), and shapes removed by path.

use std::time::Instant;

use heatseek_index::{Index, Skipped};

use crate::{
    bag_shapes, create_cache_dir, describe_shapes, described_or_skipped, files::normalise_rel,
    pass0, pool, records_from, Bags, Described1, FileEntry, IngestError, IngestOptions,
    IngestSummary, Scanned,
};

/// Adds (or replaces, by relative path) shapes in `index` with its existing vocabulary
/// and τ window. Failures are listed in the summary and in `index.skipped`.
///
/// As pieces (for a driver that runs them on several machines): [`scan_files`] (pass 0
/// with `index.params`) → [`describe_shapes`] (pass 1, no sample) →
/// [`described_or_skipped`] → [`bag_shapes`] with `index` (pass 2; only its params and
/// words are used, see [`words_only`]) → [`add_records`].
pub fn add_files(
    index: &mut Index,
    files: &[FileEntry],
    opts: &IngestOptions,
) -> Result<IngestSummary, IngestError> {
    let t0 = Instant::now();
    create_cache_dir(opts)?;
    let pool = pool(opts.jobs)?;
    pool.install(|| {
        let mut summary = IngestSummary::default();
        let params = index.params.clone();
        let (scanned, mut skipped) = pass0(files, &params, opts);
        opts.check_cancel()?;
        summary.timings.scan_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let done = describe_shapes(&scanned, None, &params, opts, None, None);
        opts.check_cancel()?;
        summary.timings.describe_s = t1.elapsed().as_secs_f64();
        let mut good = described_or_skipped(&scanned, done, &mut skipped);
        let t3 = Instant::now();
        let bags = bag_shapes(index, &scanned, &mut good, opts, None);
        opts.check_cancel()?;
        add_records(index, &scanned, good, bags, skipped, &mut summary);
        summary.timings.bags_s = t3.elapsed().as_secs_f64();
        summary.timings.total_s = t0.elapsed().as_secs_f64();
        Ok(summary)
    })
}

/// `index`'s parameters and words without its shapes, skipped files or idf: all that pass
/// 2 ([`bag_shapes`]) needs, small enough to send to every worker of a cluster.
pub fn words_only(index: &Index) -> Index {
    Index {
        params: index.params.clone(),
        vocabulary: index.vocabulary.clone(),
        local_vocabulary: index.local_vocabulary.clone(),
        shapes: Vec::new(),
        skipped: Vec::new(),
        idf: Vec::new(),
    }
}

/// The last step of [`add_files`]: one record per shape of `good` (index into `scanned`,
/// in order; ids from `index.next_id()`) whose bag in `bags` was made, replacing any
/// record or skipped entry of the same path; `skipped` (pass 0's and pass 1's failures, in
/// that order) and the failed bags recorded in `index.skipped`; idf recomputed. `summary`
/// gets the window (the index's), the per-shape counts and the skipped files (by path).
pub fn add_records(
    index: &mut Index,
    scanned: &[Scanned],
    good: Described1,
    bags: Vec<Bags>,
    mut skipped: Vec<Skipped>,
    summary: &mut IngestSummary,
) {
    summary.window = Some(index.params.descriptor.sihks.window);
    summary.window_source = "index".into();
    let first = index.next_id();
    let (records, more) = records_from(index, scanned, good, bags, first, summary);
    skipped.extend(more);
    for r in records {
        index.skipped.retain(|k| k.path != r.path);
        index.shapes.retain(|s| s.path != r.path);
        index.shapes.push(r);
    }
    for k in &skipped {
        index.skipped.retain(|x| x.path != k.path);
        index.skipped.push(k.clone());
    }
    index.shapes.sort_by(|a, b| a.path.cmp(&b.path));
    index.skipped.sort_by(|a, b| a.path.cmp(&b.path));
    index.refresh_idf();
    skipped.sort_by(|a, b| a.path.cmp(&b.path));
    summary.skipped = skipped;
}

/// Removes shapes (and skipped entries) by relative path; returns the paths that matched
/// nothing. idf is recomputed; the vocabulary and other bags are unchanged.
pub fn remove_paths(index: &mut Index, paths: &[String]) -> Vec<String> {
    let mut missing = Vec::new();
    for p in paths {
        let p = normalise_rel(p);
        let before = index.shapes.len() + index.skipped.len();
        index.shapes.retain(|s| s.path != p);
        index.skipped.retain(|s| s.path != p);
        if index.shapes.len() + index.skipped.len() == before {
            missing.push(p);
        }
    }
    index.refresh_idf();
    missing
}
