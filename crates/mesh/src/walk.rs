//! The one folder walk: which mesh files a folder holds, for `index`, `query` and `eval`.
//!
//! [`mesh_files`] lists every file under a root whose extension is a mesh format heatseek
//! reads ([`MESH_EXTENSIONS`], any case), recursively, with these rules:
//!
//! * **sorted** by path relative to the root, compared as '/'-separated strings (so the
//!   order does not depend on the file system's);
//! * **hidden** entries (name starting with `.`) are skipped, files and folders alike;
//! * **symlinked folders are not followed** (a link back up the tree cannot loop, and a
//!   folder is never walked twice); a symlink to a *file* is listed under its own name;
//! * **each file once**: two entries that are the same file (a symlinked file beside its
//!   target, a hard link) are listed once, under the first path in sorted order;
//! * a broken symlink or an entry that vanishes during the walk is left out.
//!
//! ```
//! let dir = std::env::temp_dir().join(format!("hs-walk-doc-{}", std::process::id()));
//! std::fs::create_dir_all(dir.join("b")).unwrap();
//! for f in ["b/z.obj", "a.OFF", ".hidden.ply", "notes.txt"] {
//!     std::fs::write(dir.join(f), b"").unwrap();
//! }
//! let files = heatseek_mesh::walk::mesh_files(&dir).unwrap();
//! let rel: Vec<String> = files.iter().map(|f| f.rel.clone()).collect();
//! assert_eq!(rel, ["a.OFF", "b/z.obj"]);
//! std::fs::remove_dir_all(&dir).unwrap();
//! ```

use std::collections::HashSet;
use std::io;
use std::path::{Path, PathBuf};

/// File extensions (lower case) of the formats [`crate::load_shape`] reads (`xyz`: point
/// clouds; the others may hold either).
pub const MESH_EXTENSIONS: [&str; 5] = ["obj", "off", "ply", "stl", "xyz"];

/// One mesh file found by [`mesh_files`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MeshFile {
    /// The path to open (the root joined with the relative path).
    pub path: PathBuf,
    /// The path relative to the root, '/'-separated (lossy for names that are not UTF-8).
    pub rel: String,
}

/// Whether `p` has a mesh extension ([`MESH_EXTENSIONS`], any case).
pub fn is_mesh_path(p: &Path) -> bool {
    p.extension()
        .and_then(|x| x.to_str())
        .is_some_and(|x| MESH_EXTENSIONS.contains(&x.to_ascii_lowercase().as_str()))
}

/// Why a walk failed: a folder that could not be read (the root itself, or one inside it).
#[derive(Debug, thiserror::Error)]
#[error("cannot read the folder {path}: {source}")]
pub struct WalkError {
    /// The folder.
    pub path: PathBuf,
    /// The OS error.
    #[source]
    pub source: io::Error,
}

/// The mesh files under `root` (see the module docs for the rules: sorted, hidden entries
/// skipped, symlinked folders not followed, each file once).
pub fn mesh_files(root: &Path) -> Result<Vec<MeshFile>, WalkError> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let err = |source| WalkError {
            path: dir.clone(),
            source,
        };
        for e in std::fs::read_dir(&dir).map_err(err)? {
            let e = e.map_err(err)?;
            let name = e.file_name();
            if name.to_string_lossy().starts_with('.') {
                continue;
            }
            // The entry's own type: a symlink is a symlink here, never its target.
            let Ok(ft) = e.file_type() else { continue };
            let p = e.path();
            if ft.is_dir() {
                stack.push(p);
            } else if is_mesh_path(&p) && (ft.is_file() || (ft.is_symlink() && p.is_file())) {
                let rel = relative(root, &p);
                out.push(MeshFile { path: p, rel });
            }
        }
    }
    out.sort_by(|a, b| a.rel.cmp(&b.rel));
    let mut seen = HashSet::new();
    out.retain(|f| match file_id(&f.path) {
        Some(id) => seen.insert(id),
        None => true,
    });
    Ok(out)
}

/// `p` relative to `root`, '/'-separated (the whole path if it is not under `root`: an
/// absolute one keeps one leading '/', and a Windows prefix such as `C:` its own text).
pub fn relative(root: &Path, p: &Path) -> String {
    use std::path::Component;
    let r = p.strip_prefix(root).unwrap_or(p);
    let mut lead = String::new();
    let mut parts = Vec::new();
    for c in r.components() {
        match c {
            Component::Prefix(x) => lead.push_str(&x.as_os_str().to_string_lossy()),
            Component::RootDir => lead.push('/'),
            other => parts.push(other.as_os_str().to_string_lossy().into_owned()),
        }
    }
    lead + &parts.join("/")
}

/// What makes two paths the same file: (device, inode) on Unix, the canonical path
/// elsewhere.
#[cfg(unix)]
fn file_id(p: &Path) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    let m = std::fs::metadata(p).ok()?;
    Some((m.dev(), m.ino()))
}

#[cfg(not(unix))]
fn file_id(p: &Path) -> Option<PathBuf> {
    std::fs::canonicalize(p).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rels(root: &Path) -> Vec<String> {
        mesh_files(root)
            .unwrap()
            .into_iter()
            .map(|f| f.rel)
            .collect()
    }

    #[test]
    fn sorted_hidden_skipped_names_kept() {
        let d = tempfile::tempdir().unwrap();
        let r = d.path();
        std::fs::create_dir_all(r.join("b b/ünï")).unwrap();
        std::fs::create_dir_all(r.join(".git")).unwrap();
        for f in [
            "z.stl",
            "b b/ünï/chat noir é.obj",
            "b b/a.PLY",
            ".git/x.obj",
            "b b/.swap.off",
            "readme.md",
            "A.off",
        ] {
            std::fs::write(r.join(f), b"x").unwrap();
        }
        assert_eq!(
            rels(r),
            ["A.off", "b b/a.PLY", "b b/ünï/chat noir é.obj", "z.stl"]
        );
    }

    #[cfg(unix)]
    #[test]
    fn symlink_loops_are_not_followed_and_each_file_is_listed_once() {
        use std::os::unix::fs::symlink;
        let d = tempfile::tempdir().unwrap();
        let r = d.path();
        std::fs::create_dir_all(r.join("cat/sub")).unwrap();
        std::fs::write(r.join("cat/a.obj"), b"x").unwrap();
        std::fs::write(r.join("cat/sub/b.off"), b"x").unwrap();
        symlink("..", r.join("cat/sub/loop")).unwrap(); // back up the tree
        symlink(r, r.join("cat/root")).unwrap(); // to the root itself
        symlink("a.obj", r.join("cat/link.obj")).unwrap(); // a second name for a.obj
        symlink("missing.obj", r.join("cat/broken.obj")).unwrap();
        std::fs::hard_link(r.join("cat/sub/b.off"), r.join("cat/sub/c.off")).unwrap();
        assert_eq!(rels(r), ["cat/a.obj", "cat/sub/b.off"]);
        // Walking from inside the loop gives the same files relative to there.
        assert_eq!(rels(&r.join("cat/sub")), ["b.off"]);
    }

    #[test]
    fn relative_paths_and_absolute_ones_outside_the_root() {
        let root = Path::new("/data/lib");
        assert_eq!(
            relative(root, Path::new("/data/lib/cat/a b.obj")),
            "cat/a b.obj"
        );
        // Not under the root: the whole path, with a single leading '/' (was "//tmp/x.obj").
        assert_eq!(relative(root, Path::new("/tmp/x.obj")), "/tmp/x.obj");
        assert_eq!(
            relative(Path::new("lib"), Path::new("other/x.off")),
            "other/x.off"
        );
        assert_eq!(relative(Path::new(""), Path::new("./x.ply")), "./x.ply");
    }

    #[test]
    fn a_missing_root_is_an_error_naming_it() {
        let d = tempfile::tempdir().unwrap();
        let e = mesh_files(&d.path().join("nope")).unwrap_err();
        assert!(e.to_string().contains("nope"), "{e}");
    }
}
