//! One writer at a time per library file, and the read-modify-write every writer uses.
//!
//! A writer (`heatseek index`, `add`, `remove`, and any future binding or service) takes an
//! exclusive advisory lock on `LIB.lock` beside the library (`lib.hsx` → `lib.hsx.lock`)
//! before it reads the library and holds it until its rename is done: [`LibraryWriter`]
//! does all of it. Readers ([`Index::open`]) never take the lock: they read whole
//! snapshots, which the atomic rename of [`Index::save`] guarantees.
//!
//! The lock is `flock(2)` through std's [`File::lock`]: the kernel drops it when its
//! holder's process exits in any way (kill -9 included), so no stale lock ever needs a
//! human. The lock file itself stays; it holds the holder's pid and start time while
//! locked (so a waiting writer can name it) and is emptied on release. Do not delete it
//! while writers run: a writer waiting on the deleted file and one locking a new file would
//! both proceed.
//!
//! Second line of defence, for programs that write the library without the lock: the
//! writer remembers the length and CRC-32 of the bytes it read (or that there was no file)
//! and, just before its rename, checks the file on disk still matches; if not it refuses
//! with [`LockError::Changed`] instead of overwriting. The index file format is unchanged.

use std::fmt;
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use crate::{Index, IndexError};

/// Test hook (hidden, for the concurrency tests only): a writer sleeps this many
/// milliseconds while holding the lock, after its work and before its check and rename, so
/// a test can race, block or kill it at a known point.
pub const TEST_HOLD_ENV: &str = "HEATSEEK_TEST_HOLD_LOCK_MS";

/// What a writer does when another writer holds the lock.
#[derive(Clone, Copy)]
pub enum Wait<'a> {
    /// Return [`LockError::Held`] at once (`--no-wait`).
    Fail,
    /// Call the function once with the library and the holder, then wait for the lock.
    Block(&'a dyn Fn(&Path, &Holder)),
}

impl Wait<'_> {
    /// Wait, printing [`eprint_waiting`]'s line once: what the CLI does.
    pub fn printing() -> Wait<'static> {
        Wait::Block(&eprint_waiting)
    }
}

/// The line every waiting writer prints once to stderr:
/// "waiting for the lock on LIB held by pid N since …".
pub fn eprint_waiting(library: &Path, holder: &Holder) {
    eprintln!(
        "waiting for the lock on {} held by {holder}",
        library.display()
    );
}

/// Who holds a lock, as the holder wrote it into the lock file.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Holder {
    /// Process id; `None` if the holder had not written it yet (or the file is foreign).
    pub pid: Option<u32>,
    /// When it took the lock, seconds since the Unix epoch.
    pub since: Option<u64>,
}

impl fmt::Display for Holder {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.pid {
            Some(pid) => write!(f, "pid {pid}")?,
            None => write!(f, "a process that has not written its pid")?,
        }
        if let Some(s) = self.since {
            write!(f, " since {}", utc(s))?;
            let now = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(s);
            write!(f, " ({} s ago)", now.saturating_sub(s))?;
        }
        Ok(())
    }
}

/// Why a writer could not lock, read or write its library.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// The lock file could not be opened, locked or written.
    #[error("{path}: cannot lock: {source}")]
    Io {
        /// The lock file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// Another writer holds the lock and [`Wait::Fail`] was asked for.
    #[error("{library} is locked by another writer: {holder}")]
    Held {
        /// The library.
        library: PathBuf,
        /// Who holds it.
        holder: Holder,
    },
    /// The library on disk is not the one this writer read: something wrote it without the
    /// lock. Nothing was written.
    #[error("{library} changed on disk since this writer read it ({what}): something wrote it without taking the lock; refusing to overwrite it (nothing was written, run again to apply the change to the new file)")]
    Changed {
        /// The library.
        library: PathBuf,
        /// What differs.
        what: String,
    },
    /// Reading, decoding or saving the library failed.
    #[error(transparent)]
    Index(#[from] IndexError),
}

/// The lock file of a library: its name plus `.lock`, in the same folder.
pub fn lock_path(library: &Path) -> PathBuf {
    let mut name = library
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_else(|| "library".into());
    name.push(".lock");
    library.with_file_name(name)
}

/// An exclusive lock on one library, released on drop (or when the process dies).
#[derive(Debug)]
pub struct WriterLock {
    file: File,
    path: PathBuf,
}

impl WriterLock {
    /// Takes the lock on `library` (creating its lock file if needed), then writes this
    /// process's pid and the time into the lock file.
    pub fn acquire(library: &Path, wait: Wait<'_>) -> Result<WriterLock, LockError> {
        let path = lock_path(library);
        let io = |source| LockError::Io {
            path: path.clone(),
            source,
        };
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::Error(e)) => return Err(io(e)),
            Err(TryLockError::WouldBlock) => {
                let holder = read_holder(&path);
                match wait {
                    Wait::Fail => {
                        return Err(LockError::Held {
                            library: library.to_path_buf(),
                            holder,
                        })
                    }
                    Wait::Block(notify) => {
                        notify(library, &holder);
                        file.lock().map_err(io)?;
                    }
                }
            }
        }
        let mut lock = WriterLock {
            file,
            path: path.clone(),
        };
        lock.write_holder().map_err(io)?;
        Ok(lock)
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn write_holder(&mut self) -> std::io::Result<()> {
        let since = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        let text = format!("pid {}\nsince {since}\n", std::process::id());
        self.file.set_len(0)?;
        self.file.seek(SeekFrom::Start(0))?;
        self.file.write_all(text.as_bytes())
    }
}

impl Drop for WriterLock {
    fn drop(&mut self) {
        // Empty the file while still holding the lock, so no one reads a gone holder.
        let _ = self.file.set_len(0);
        let _ = self.file.unlock();
    }
}

/// Reads the holder's pid and start time. A holder writes them just after it gets the
/// lock, so an empty file is retried briefly before giving up on naming it.
fn read_holder(path: &Path) -> Holder {
    let mut h = Holder::default();
    for _ in 0..20 {
        let text = std::fs::read_to_string(path).unwrap_or_default();
        for line in text.lines() {
            if let Some(v) = line.strip_prefix("pid ") {
                h.pid = v.trim().parse().ok();
            } else if let Some(v) = line.strip_prefix("since ") {
                h.since = v.trim().parse().ok();
            }
        }
        if h.pid.is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    h
}

/// A Unix time as `YYYY-MM-DD hh:mm:ss UTC` (no time-zone database needed).
pub fn utc(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// What the library file was when the writer read it (or took the lock).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Seen {
    Absent,
    Bytes { len: u64, crc: u32 },
}

impl Seen {
    fn of(bytes: &[u8]) -> Seen {
        Seen::Bytes {
            len: bytes.len() as u64,
            crc: crc32fast::hash(bytes),
        }
    }

    fn on_disk(path: &Path) -> Result<Seen, IndexError> {
        match std::fs::read(path) {
            Ok(b) => Ok(Seen::of(&b)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Seen::Absent),
            Err(source) => Err(IndexError::Io {
                path: path.to_path_buf(),
                source,
            }),
        }
    }

    fn describe(&self) -> String {
        match self {
            Seen::Absent => "no file".into(),
            Seen::Bytes { len, crc } => format!("{len} bytes, CRC-32 {crc:08x}"),
        }
    }
}

/// A library held for writing: the lock plus what the file was when this writer saw it.
/// Open ([`LibraryWriter::open`] to change it, [`LibraryWriter::create`] to replace it
/// whole), change the index, then [`LibraryWriter::commit`]. Dropping it without a commit
/// writes nothing and releases the lock.
#[derive(Debug)]
pub struct LibraryWriter {
    lock: WriterLock,
    path: PathBuf,
    seen: Seen,
}

impl LibraryWriter {
    /// Locks an existing library and reads it (`heatseek add`, `remove`). A missing file is
    /// an error and leaves no lock file behind.
    pub fn open(path: &Path, wait: Wait<'_>) -> Result<(LibraryWriter, Index), LockError> {
        std::fs::metadata(path).map_err(|source| IndexError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let lock = WriterLock::acquire(path, wait)?;
        let bytes = std::fs::read(path).map_err(|source| IndexError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let index = Index::from_bytes(&bytes, path)?;
        let w = LibraryWriter {
            lock,
            path: path.to_path_buf(),
            seen: Seen::of(&bytes),
        };
        Ok((w, index))
    }

    /// Locks a library that will be replaced whole (`heatseek index`); it may not exist
    /// yet. Take it before the work starts, so that two such writers do not race.
    pub fn create(path: &Path, wait: Wait<'_>) -> Result<LibraryWriter, LockError> {
        let lock = WriterLock::acquire(path, wait)?;
        let seen = Seen::on_disk(path)?;
        Ok(LibraryWriter {
            lock,
            path: path.to_path_buf(),
            seen,
        })
    }

    /// The library file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Checks that the file on disk is still the one this writer saw, then saves `index`
    /// atomically and releases the lock. On [`LockError::Changed`] nothing is written.
    pub fn commit(self, index: &Index) -> Result<(), LockError> {
        if let Some(ms) = std::env::var(TEST_HOLD_ENV)
            .ok()
            .and_then(|v| v.parse::<u64>().ok())
        {
            std::thread::sleep(Duration::from_millis(ms));
        }
        let now = Seen::on_disk(&self.path)?;
        if now != self.seen {
            return Err(LockError::Changed {
                library: self.path.clone(),
                what: format!("read {}, now {}", self.seen.describe(), now.describe()),
            });
        }
        index.save(&self.path)?;
        drop(self.lock);
        Ok(())
    }
}
