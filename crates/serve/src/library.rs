//! The library as immutable snapshots: every request takes the current one (an `Arc`), so
//! a reload swaps the pointer and requests in flight finish on the snapshot they started
//! with. A new file that does not open is refused and the old snapshot kept.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, RwLock};
use std::time::SystemTime;

use heatseek_index::ShapeRecord;
use heatseek_query::{QueryError, Searcher};

/// What identifies one version of the library file on disk: an atomic rename (how
/// `Index::save` writes) changes the inode and the modification time.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FileStamp {
    len: u64,
    modified: Option<SystemTime>,
    inode: u64,
}

impl FileStamp {
    /// The stamp of `path` now (an error when it cannot be read).
    pub fn of(path: &Path) -> std::io::Result<FileStamp> {
        let m = std::fs::metadata(path)?;
        #[cfg(unix)]
        let inode = std::os::unix::fs::MetadataExt::ino(&m);
        #[cfg(not(unix))]
        let inode = 0;
        Ok(FileStamp {
            len: m.len(),
            modified: m.modified().ok(),
            inode,
        })
    }
}

/// One opened version of the library.
pub struct Snapshot {
    /// The searcher (owns the index).
    pub searcher: Searcher,
    /// Counts from 1; +1 per accepted reload.
    pub generation: u64,
    /// The file's stamp when it was read.
    pub stamp: Option<FileStamp>,
    by_id: HashMap<u32, usize>,
}

impl Snapshot {
    fn new(searcher: Searcher, generation: u64, stamp: Option<FileStamp>) -> Snapshot {
        let by_id = searcher
            .index()
            .shapes
            .iter()
            .enumerate()
            .map(|(i, s)| (s.id, i))
            .collect();
        Snapshot {
            searcher,
            generation,
            stamp,
            by_id,
        }
    }

    /// The shape with this id, if the library has it.
    pub fn shape(&self, id: u32) -> Option<&ShapeRecord> {
        self.by_id
            .get(&id)
            .map(|&i| &self.searcher.index().shapes[i])
    }
}

/// What a reload did.
#[derive(Debug, PartialEq, Eq)]
pub enum Reload {
    /// The file did not change since the last look.
    Unchanged,
    /// A new snapshot is in place (its generation).
    Swapped(u64),
    /// The new file was refused (the message); the old snapshot stays.
    Refused(String),
}

/// The served library: the file and its current snapshot.
pub struct Library {
    path: PathBuf,
    current: RwLock<Arc<Snapshot>>,
    /// The stamp of the last file looked at (accepted or refused), so a refused file is
    /// reported once, not at every poll.
    seen: Mutex<Option<FileStamp>>,
    last_error: Mutex<Option<String>>,
}

impl Library {
    /// Opens the library file (an error names it and says what is wrong).
    pub fn open(path: &Path) -> Result<Library, QueryError> {
        let stamp = FileStamp::of(path).ok();
        let searcher = Searcher::open(path)?;
        Ok(Library {
            path: path.to_path_buf(),
            current: RwLock::new(Arc::new(Snapshot::new(searcher, 1, stamp.clone()))),
            seen: Mutex::new(stamp),
            last_error: Mutex::new(None),
        })
    }

    /// The library file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The current snapshot.
    pub fn snapshot(&self) -> Arc<Snapshot> {
        self.current
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// Why the last reload was refused, while the file on disk is still that refused one.
    pub fn last_error(&self) -> Option<String> {
        self.last_error
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// Reloads when the file changed since the last look (`force`: even if it did not, as
    /// on SIGHUP). Opening happens outside the lock; the swap is one pointer store.
    pub fn reload(&self, force: bool) -> Reload {
        let stamp = FileStamp::of(&self.path).ok();
        {
            let seen = self.seen.lock().unwrap_or_else(|e| e.into_inner());
            if !force && *seen == stamp {
                return Reload::Unchanged;
            }
        }
        let outcome = match Searcher::open(&self.path) {
            Ok(searcher) => {
                let mut cur = self.current.write().unwrap_or_else(|e| e.into_inner());
                let generation = cur.generation + 1;
                *cur = Arc::new(Snapshot::new(searcher, generation, stamp.clone()));
                *self.last_error.lock().unwrap_or_else(|e| e.into_inner()) = None;
                Reload::Swapped(generation)
            }
            Err(e) => {
                let msg = format!("{}: {e}", self.path.display());
                let msg = if e.to_string().contains(&self.path.display().to_string()) {
                    e.to_string()
                } else {
                    msg
                };
                *self.last_error.lock().unwrap_or_else(|e| e.into_inner()) = Some(msg.clone());
                Reload::Refused(msg)
            }
        };
        *self.seen.lock().unwrap_or_else(|e| e.into_inner()) = stamp;
        outcome
    }
}
