//! Which files a collection holds: the folder walk, `path,class` labels, entries for
//! files given one by one, and the default cache folder.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::{IngestError, IngestOptions};

/// One file to ingest: where it is, its path relative to the collection root, its class.
pub type FileEntry = (PathBuf, String, String);

/// Lists the meshes under `root` with the one folder walk ([`heatseek_mesh::walk::mesh_files`]:
/// recursive, sorted by relative path ('/'-separated), hidden entries skipped, symlinked
/// folders not followed, each file once); class = the parent folder relative to `root`
/// ("unlabelled" for files directly in `root`).
pub fn scan_dir(root: &Path) -> Result<Vec<FileEntry>, IngestError> {
    let files = heatseek_mesh::walk::mesh_files(root).map_err(|e| IngestError::Io {
        path: e.path,
        source: e.source,
    })?;
    Ok(files
        .into_iter()
        .map(|f| {
            let class = match f.rel.rfind('/') {
                Some(i) => f.rel[..i].to_string(),
                None => "unlabelled".to_string(),
            };
            (f.path, f.rel, class)
        })
        .collect())
}

/// `p` relative to `root`, '/'-separated (the whole path if it is not under `root`).
pub fn relative(root: &Path, p: &Path) -> String {
    heatseek_mesh::walk::relative(root, p)
}

/// Entries for mesh files given one by one (`heatseek add`, the Python package): the stored
/// path is the file relative to `root` (the path as given without one, less a leading
/// `./`), the class is `class`, else the parent folder of that relative path
/// ("unlabelled" for none).
pub fn file_entries(files: &[PathBuf], root: Option<&Path>, class: Option<&str>) -> Vec<FileEntry> {
    files
        .iter()
        .map(|f| {
            let rel = relative(root.unwrap_or(Path::new("")), f);
            let rel = rel.trim_start_matches("./").to_string();
            let class = class
                .map(str::to_string)
                .unwrap_or_else(|| match rel.rfind('/') {
                    Some(i) => rel[..i].to_string(),
                    None => "unlabelled".into(),
                });
            (f.clone(), rel, class)
        })
        .collect()
}

/// The descriptor cache a library uses unless told otherwise: `LIB.hsx.cache` beside it.
pub fn default_cache_dir(library: &Path) -> PathBuf {
    let name = library
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "library".into());
    library.with_file_name(format!("{name}.cache"))
}

pub(crate) fn normalise_rel(s: &str) -> String {
    let s = s.trim().replace('\\', "/");
    let s = s.trim_start_matches("./");
    s.to_string()
}

/// Reads a `path,class` CSV (an optional `path,class` header; paths relative to the
/// collection root; quotes around a field are removed; blank lines and `#` comments are
/// ignored).
pub fn read_labels(path: &Path) -> Result<BTreeMap<String, String>, IngestError> {
    let text = std::fs::read_to_string(path).map_err(|source| IngestError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut out = BTreeMap::new();
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        let Some((p, c)) = l.rsplit_once(',') else {
            return Err(IngestError::Labels {
                path: path.to_path_buf(),
                line: i + 1,
                reason: format!("expected `path,class`, got {l:?}"),
            });
        };
        let unq = |s: &str| s.trim().trim_matches('"').to_string();
        let (p, c) = (normalise_rel(&unq(p)), unq(c));
        if i == 0 && p.eq_ignore_ascii_case("path") && c.eq_ignore_ascii_case("class") {
            continue;
        }
        if p.is_empty() || c.is_empty() {
            return Err(IngestError::Labels {
                path: path.to_path_buf(),
                line: i + 1,
                reason: "empty path or class".into(),
            });
        }
        out.insert(p, c);
    }
    Ok(out)
}

/// The files [`ingest_dir`] indexes: `root` scanned ([`scan_dir`]) with `opts.labels`
/// applied, and the label entries that matched no file.
pub fn collection_files(
    root: &Path,
    opts: &IngestOptions,
) -> Result<(Vec<FileEntry>, Vec<String>), IngestError> {
    let mut files = scan_dir(root)?;
    let mut unmatched = Vec::new();
    if let Some(lp) = &opts.labels {
        let mut labels = read_labels(lp)?;
        for f in files.iter_mut() {
            if let Some(c) = labels.remove(&f.1) {
                f.2 = c;
            }
        }
        unmatched = labels.into_keys().collect();
    }
    Ok((files, unmatched))
}
