//! The on-disk container shared by the index file and the descriptor cache: a fixed header
//! (magic, format version, body length, CRC-32 of the body) followed by a bincode 2 body.
//!
//! Layout (little endian):
//!
//! | offset | size | field                                   |
//! |-------:|-----:|-----------------------------------------|
//! | 0      | 8    | magic (`HSXINDEX` for an index)         |
//! | 8      | 4    | format version                          |
//! | 12     | 8    | body length in bytes                    |
//! | 20     | 4    | CRC-32 (crc32fast) of version, length and body |
//! | 24     | n    | body: bincode 2 (standard config, serde) |
//!
//! Opening checks, in this order, and names the first problem: too short for a header
//! (truncated), wrong magic, newer version, body shorter than announced (truncated), extra
//! bytes after the body, checksum mismatch, undecodable body. Nothing here panics on any
//! input: every length is checked before it is used, and the decoder may claim at most 8
//! bytes of memory per body byte (so a forged length prefix cannot allocate gigabytes).
//!
//! Writing is atomic: [`write_atomic`] writes a temporary file in the destination's folder,
//! flushes and syncs it, then renames it over the destination, so a crash mid-write leaves
//! the previous file as it was. Concurrent writers of one path never share a temporary
//! file (see `temp_suffix`); the last rename wins, whole (`*.hsx.tmp*` is git-ignored).

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::Serialize;

/// Size of the fixed header in bytes.
pub const HEADER_LEN: usize = 24;

/// The decoder never claims more than this for one body (4 GiB), whatever its size.
const DECODE_LIMIT: usize = 1 << 32;

/// Bytes of memory the decoder may claim per body byte. bincode claims `size_of` of each
/// value it decodes (8 for a `u64`/`usize` varint that takes 1 byte, the length of a string
/// before allocating it), and no type in these files has a wider integer, so a real body
/// never claims more than 8 per byte; a forged length prefix (a string of 2^31 bytes in a
/// 600-byte file) is refused before its allocation.
const CLAIM_PER_BYTE: usize = 8;

/// What is wrong with a container's bytes. Each case has its own message, because the user
/// needs to know whether to re-index (corrupt, truncated) or upgrade heatseek (newer).
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum FormatError {
    /// Fewer bytes than the header or than the header announces.
    #[error("file is truncated: expected {expected} bytes, found {found}")]
    Truncated {
        /// Bytes the header (or the header itself) needs.
        expected: u64,
        /// Bytes present.
        found: u64,
    },
    /// The first eight bytes are not this kind of file's magic.
    #[error("not a {what} (wrong magic bytes {found:?}, expected {expected:?})")]
    WrongMagic {
        /// Kind of file expected, e.g. "heatseek index".
        what: &'static str,
        /// The bytes found, lossily as text.
        found: String,
        /// The magic expected, as text.
        expected: String,
    },
    /// Written by a newer heatseek with a format this build cannot read.
    #[error("written by a newer heatseek: format version {found}, this build reads up to version {supported}")]
    NewerVersion {
        /// Version in the file.
        found: u32,
        /// Highest version this build reads.
        supported: u32,
    },
    /// A version older than any this build reads.
    #[error(
        "format version {found} is no longer supported (this build reads {oldest}..={supported})"
    )]
    OlderVersion {
        /// Version in the file.
        found: u32,
        /// Oldest version this build reads.
        oldest: u32,
        /// Highest version this build reads.
        supported: u32,
    },
    /// Bytes after the announced body: the file was overwritten or concatenated.
    #[error("file has {extra} unexpected bytes after its body")]
    TrailingBytes {
        /// Number of extra bytes.
        extra: u64,
    },
    /// The body's CRC-32 does not match the header: the file is corrupted.
    #[error(
        "checksum mismatch (stored {stored:08x}, computed {computed:08x}): the file is corrupted"
    )]
    Checksum {
        /// CRC in the header.
        stored: u32,
        /// CRC of the bytes present.
        computed: u32,
    },
    /// The checksum matched but the body does not decode (a bug, or a forged checksum).
    #[error("body does not decode: {0}")]
    Decode(String),
}

/// Parameters of one container kind.
#[derive(Clone, Copy, Debug)]
pub struct Kind {
    /// Eight magic bytes.
    pub magic: [u8; 8],
    /// Version written.
    pub version: u32,
    /// Oldest version read.
    pub oldest: u32,
    /// Human name for messages.
    pub what: &'static str,
}

fn crc(version: u32, body: &[u8]) -> u32 {
    let mut h = crc32fast::Hasher::new();
    h.update(&version.to_le_bytes());
    h.update(&(body.len() as u64).to_le_bytes());
    h.update(body);
    h.finalize()
}

/// Serialises `value` into header + body bytes.
pub fn encode<T: Serialize>(kind: &Kind, value: &T) -> Result<Vec<u8>, String> {
    let body = bincode::serde::encode_to_vec(value, bincode::config::standard())
        .map_err(|e| e.to_string())?;
    let mut out = Vec::with_capacity(HEADER_LEN + body.len());
    out.extend_from_slice(&kind.magic);
    out.extend_from_slice(&kind.version.to_le_bytes());
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc(kind.version, &body).to_le_bytes());
    out.extend_from_slice(&body);
    Ok(out)
}

/// The format version the header of `bytes` claims, when it starts with `kind`'s magic
/// (nothing checked beyond that: [`decode`] checks the rest).
pub fn version_of(kind: &Kind, bytes: &[u8]) -> Option<u32> {
    (bytes.len() >= 12 && bytes[..8] == kind.magic).then(|| le_u32(&bytes[8..12]))
}

fn le_u32(b: &[u8]) -> u32 {
    u32::from_le_bytes([b[0], b[1], b[2], b[3]])
}

fn le_u64(b: &[u8]) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[..8]);
    u64::from_le_bytes(a)
}

/// Checks the header and checksum of `bytes` and decodes the body. Returns the value and
/// the file's format version.
pub fn decode<T: DeserializeOwned>(kind: &Kind, bytes: &[u8]) -> Result<(T, u32), FormatError> {
    let found = bytes.len() as u64;
    // The magic first (even on a short file, if its prefix is wrong, say so).
    let m = bytes.len().min(8);
    if bytes[..m] != kind.magic[..m] {
        return Err(FormatError::WrongMagic {
            what: kind.what,
            found: String::from_utf8_lossy(&bytes[..m]).into_owned(),
            expected: String::from_utf8_lossy(&kind.magic).into_owned(),
        });
    }
    if bytes.len() < HEADER_LEN {
        return Err(FormatError::Truncated {
            expected: HEADER_LEN as u64,
            found,
        });
    }
    let version = le_u32(&bytes[8..12]);
    if version > kind.version {
        return Err(FormatError::NewerVersion {
            found: version,
            supported: kind.version,
        });
    }
    if version < kind.oldest {
        return Err(FormatError::OlderVersion {
            found: version,
            oldest: kind.oldest,
            supported: kind.version,
        });
    }
    let body_len = le_u64(&bytes[12..20]);
    let stored = le_u32(&bytes[20..24]);
    let have = found - HEADER_LEN as u64;
    if have < body_len {
        return Err(FormatError::Truncated {
            // Saturating: a damaged header may announce up to 2⁶⁴ − 1 body bytes (found by
            // the index_file and descriptor_cache fuzz targets, an overflow panic with
            // overflow checks on and a wrong message without).
            expected: (HEADER_LEN as u64).saturating_add(body_len),
            found,
        });
    }
    if have > body_len {
        return Err(FormatError::TrailingBytes {
            extra: have - body_len,
        });
    }
    let body = &bytes[HEADER_LEN..];
    let computed = crc(version, body);
    if computed != stored {
        return Err(FormatError::Checksum { stored, computed });
    }
    let (value, used) =
        decode_limited::<T>(body).map_err(|e| FormatError::Decode(e.to_string()))?;
    if used != body.len() {
        return Err(FormatError::Decode(format!(
            "{} bytes left over after the body",
            body.len() - used
        )));
    }
    Ok((value, version))
}

/// Decodes `body` with a claim limit of [`CLAIM_PER_BYTE`] × its length (rounded up to a
/// power of four, at least 64 KiB, at most [`DECODE_LIMIT`]): bincode's limit is a
/// compile-time constant, so one is picked from a ladder. Memory for a hostile body thus
/// stays within a small multiple of its size.
fn decode_limited<T: DeserializeOwned>(
    body: &[u8],
) -> Result<(T, usize), bincode::error::DecodeError> {
    let need = body.len().saturating_mul(CLAIM_PER_BYTE);
    macro_rules! ladder {
        ($($bits:literal),*) => {
            $(
                if need <= 1usize << $bits {
                    let cfg = bincode::config::standard().with_limit::<{ 1usize << $bits }>();
                    return bincode::serde::decode_from_slice::<T, _>(body, cfg);
                }
            )*
        };
    }
    ladder!(16, 18, 20, 22, 24, 26, 28, 30);
    let cfg = bincode::config::standard().with_limit::<DECODE_LIMIT>();
    bincode::serde::decode_from_slice::<T, _>(body, cfg)
}

/// Where a test wants the writer to fail: after this many bytes of the temporary file are
/// written, the write returns an error (as a full disk or a crash would stop it).
#[derive(Clone, Copy, Debug, Default)]
pub struct Fault {
    /// Fail after writing this many bytes; `None` = no fault.
    pub after_bytes: Option<usize>,
}

/// A temporary-file suffix no other writer uses: pid, a per-process random nonce (pids
/// repeat across containers sharing a folder) and a counter (threads of one process).
fn temp_suffix() -> String {
    use std::hash::{BuildHasher, Hasher};
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::OnceLock;
    static NONCE: OnceLock<u64> = OnceLock::new();
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let nonce = *NONCE.get_or_init(|| {
        // RandomState is seeded from the OS's randomness.
        let mut h = std::collections::hash_map::RandomState::new().build_hasher();
        h.write_u128(
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_nanos())
                .unwrap_or(0),
        );
        h.finish()
    });
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    format!("{}-{nonce:016x}-{n}", std::process::id())
}

/// Writes `bytes` to `path` atomically: temporary file in the same folder, write, flush,
/// fsync, rename over `path`, then fsync the folder (best effort). On any error the
/// temporary file is removed and `path` is untouched.
pub fn write_atomic(path: &Path, bytes: &[u8], fault: Fault) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::InvalidInput, "no file name"))?
        .to_string_lossy()
        .into_owned();
    let tmp = dir.join(format!(".{name}.tmp{}", temp_suffix()));
    let result = (|| {
        // create_new: a name clash (which the suffix makes vanishingly unlikely) fails
        // instead of two writers sharing one temporary file.
        let mut f = OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        match fault.after_bytes {
            Some(k) if k < bytes.len() => {
                f.write_all(&bytes[..k])?;
                f.flush()?;
                return Err(std::io::Error::other(format!(
                    "injected write failure after {k} bytes"
                )));
            }
            _ => f.write_all(bytes)?,
        }
        f.flush()?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)?;
        if let Ok(d) = File::open(&dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
