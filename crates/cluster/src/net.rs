//! Connecting the processes: one TCP connection per pair, made here (not by timely's own
//! `create_sockets`, which retries forever and prints to stdout) with a deadline and a
//! handshake that checks every process runs the same job, then handed to timely's
//! `initialize_networking_from_sockets`.
//!
//! As in timely, process `i` connects to every `j < i` and accepts every `j > i` on its
//! own address from the host file. Each side sends a [`HELLO_LEN`]-byte hello: magic,
//! its process index, the process count, workers per process, the file count and the
//! job's fingerprint (blake3 of the parameters and the file list); a difference is an
//! error on both sides, naming the other process. A connection to a stray client (wrong
//! magic) is dropped and the wait goes on.

use std::io::{self, Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream, ToSocketAddrs};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::ClusterError;

const MAGIC: [u8; 8] = *b"HSCLUST1";
/// Bytes of a hello.
pub const HELLO_LEN: usize = 8 + 4 + 4 + 4 + 8 + 32;

/// What a process says about itself when it connects.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Hello {
    pub process: u32,
    pub processes: u32,
    pub workers: u32,
    pub files: u64,
    pub fingerprint: [u8; 32],
}

impl Hello {
    fn encode(&self) -> [u8; HELLO_LEN] {
        let mut b = [0u8; HELLO_LEN];
        b[..8].copy_from_slice(&MAGIC);
        b[8..12].copy_from_slice(&self.process.to_le_bytes());
        b[12..16].copy_from_slice(&self.processes.to_le_bytes());
        b[16..20].copy_from_slice(&self.workers.to_le_bytes());
        b[20..28].copy_from_slice(&self.files.to_le_bytes());
        b[28..].copy_from_slice(&self.fingerprint);
        b
    }

    /// `None` for bytes that are not a hello (another program on the port).
    fn decode(b: &[u8; HELLO_LEN]) -> Option<Self> {
        if b[..8] != MAGIC {
            return None;
        }
        let u32_at = |i: usize| u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        let mut files = [0u8; 8];
        files.copy_from_slice(&b[20..28]);
        let mut fingerprint = [0u8; 32];
        fingerprint.copy_from_slice(&b[28..]);
        Some(Self {
            process: u32_at(8),
            processes: u32_at(12),
            workers: u32_at(16),
            files: u64::from_le_bytes(files),
            fingerprint,
        })
    }

    /// Why `other` (process `other.process`) cannot run with us, if it cannot.
    fn mismatch(&self, other: &Hello) -> Option<String> {
        if other.processes != self.processes {
            return Some(format!(
                "its host file has {} process(es), ours {}",
                other.processes, self.processes
            ));
        }
        if other.workers != self.workers {
            return Some(format!(
                "it runs {} worker(s) per process, we run {} (--workers must be the same everywhere)",
                other.workers, self.workers
            ));
        }
        if other.files != self.files {
            return Some(format!(
                "it sees {} file(s) in the collection, we see {} (every process must see the same folder: a shared filesystem)",
                other.files, self.files
            ));
        }
        if other.fingerprint != self.fingerprint {
            return Some(
                "its parameters or file list differ from ours (same files, classes and index flags are needed everywhere)"
                    .into(),
            );
        }
        None
    }
}

/// Bytes that crossed the network, both directions, over every connection of a process,
/// and when each other process was last heard from (the stall deadline's clock).
#[derive(Debug)]
pub struct Traffic {
    pub sent: AtomicU64,
    pub received: AtomicU64,
    start: Instant,
    /// Per process: milliseconds after `start` when bytes last arrived from it (`None`:
    /// this process, or no connection).
    heard: Vec<Option<AtomicU64>>,
}

impl Traffic {
    /// Counters for a process connected to the processes where `connected` is true, each
    /// heard from now.
    pub fn new(connected: &[bool]) -> Self {
        Self {
            sent: AtomicU64::new(0),
            received: AtomicU64::new(0),
            start: Instant::now(),
            heard: connected
                .iter()
                .map(|c| c.then(|| AtomicU64::new(0)))
                .collect(),
        }
    }

    fn heard_from(&self, process: usize) {
        if let Some(Some(h)) = self.heard.get(process) {
            h.store(self.start.elapsed().as_millis() as u64, Ordering::Relaxed);
        }
    }

    /// The process heard from least recently, and for how long, when that is longer than
    /// `limit`.
    pub fn silent(&self, limit: Duration) -> Option<(usize, Duration)> {
        let now = self.start.elapsed();
        self.heard
            .iter()
            .enumerate()
            .filter_map(|(p, h)| {
                let at = Duration::from_millis(h.as_ref()?.load(Ordering::Relaxed));
                Some((p, now.saturating_sub(at)))
            })
            .filter(|(_, quiet)| *quiet > limit)
            .max_by_key(|(p, quiet)| (*quiet, std::cmp::Reverse(*p)))
    }
}

/// A connection to another process, counting its bytes (what timely reads and writes)
/// and noting when it last sent something.
pub struct Peer {
    stream: TcpStream,
    process: usize,
    traffic: Arc<Traffic>,
}

impl Read for Peer {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.stream.read(buf)?;
        self.traffic.received.fetch_add(n as u64, Ordering::Relaxed);
        if n > 0 {
            self.traffic.heard_from(self.process);
        }
        Ok(n)
    }
}

impl Write for Peer {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.stream.write(buf)?;
        self.traffic.sent.fetch_add(n as u64, Ordering::Relaxed);
        Ok(n)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.stream.flush()
    }
}

impl timely::communication::allocator::zero_copy::stream::Stream for Peer {
    fn try_clone(&self) -> io::Result<Self> {
        Ok(Self {
            stream: self.stream.try_clone()?,
            process: self.process,
            traffic: self.traffic.clone(),
        })
    }
    fn set_nonblocking(&self, nonblocking: bool) -> io::Result<()> {
        self.stream.set_nonblocking(nonblocking)
    }
    fn shutdown(&self, how: Shutdown) -> io::Result<()> {
        self.stream.shutdown(how)
    }
}

/// A connection that stops answering is an error within about 30 s, not a wait forever:
/// TCP keepalive probes on an idle connection, and on Linux a user timeout for data that
/// is not acknowledged (a host that vanished without closing its sockets). Neither helps
/// when the remote kernel still answers but the process does not (stopped, hung, its
/// receive buffer full): that is the stall deadline's job ([`Traffic::silent`], checked
/// by every worker while it works or waits; every live worker sends something about once
/// a second).
fn tune(s: &TcpStream) -> io::Result<()> {
    s.set_nodelay(true)?;
    let sock = socket2::SockRef::from(s);
    let ka = socket2::TcpKeepalive::new().with_time(Duration::from_secs(10));
    #[cfg(any(target_os = "linux", target_os = "macos", target_os = "windows"))]
    let ka = ka.with_interval(Duration::from_secs(5));
    #[cfg(any(target_os = "linux", target_os = "macos"))]
    let ka = ka.with_retries(4);
    sock.set_tcp_keepalive(&ka)?;
    #[cfg(target_os = "linux")]
    sock.set_tcp_user_timeout(Some(Duration::from_secs(30)))?;
    Ok(())
}

fn read_hello(s: &mut TcpStream, deadline: Instant) -> io::Result<Option<Hello>> {
    let left = deadline
        .saturating_duration_since(Instant::now())
        .max(Duration::from_millis(100));
    s.set_read_timeout(Some(left))?;
    let mut b = [0u8; HELLO_LEN];
    s.read_exact(&mut b)?;
    Ok(Hello::decode(&b))
}

/// Connects this process (`me.process`) to every other one in `hosts` before
/// `deadline`: the sockets in process order, `None` at our own place, and the counters of
/// their traffic.
pub fn connect_all(
    hosts: &[String],
    me: Hello,
    deadline: Instant,
) -> Result<(Vec<Option<Peer>>, Arc<Traffic>), ClusterError> {
    let my = me.process as usize;
    let n = hosts.len();
    let listener = TcpListener::bind(hosts[my].as_str()).map_err(|e| ClusterError::Bind {
        address: hosts[my].clone(),
        reason: e.to_string(),
    })?;
    let (lower, upper) = std::thread::scope(|sc| {
        let up = sc.spawn(|| accept_higher(&listener, hosts, me, deadline));
        let low = connect_lower(hosts, me, deadline);
        let up = up.join().unwrap_or_else(|_| {
            Err(ClusterError::Connect {
                process: my,
                address: hosts[my].clone(),
                reason: "the accepting thread failed".into(),
            })
        });
        (low, up)
    });
    let (lower, upper) = (lower?, upper?);
    let connected: Vec<bool> = (0..n).map(|j| j != my).collect();
    let traffic = Arc::new(Traffic::new(&connected));
    let mut out: Vec<Option<Peer>> = Vec::with_capacity(n);
    for (process, s) in lower
        .into_iter()
        .chain(std::iter::once(None))
        .chain(upper)
        .enumerate()
    {
        out.push(s.map(|stream| Peer {
            stream,
            process,
            traffic: traffic.clone(),
        }));
    }
    for (j, p) in out.iter().enumerate() {
        if let Some(p) = p {
            let r = p
                .stream
                .set_read_timeout(None)
                .and_then(|_| p.stream.set_write_timeout(None))
                .and_then(|_| tune(&p.stream));
            r.map_err(|e| ClusterError::Connect {
                process: j,
                address: hosts[j].clone(),
                reason: e.to_string(),
            })?;
        }
    }
    Ok((out, traffic))
}

fn connect_lower(
    hosts: &[String],
    me: Hello,
    deadline: Instant,
) -> Result<Vec<Option<TcpStream>>, ClusterError> {
    let mut out = Vec::new();
    for (j, address) in hosts.iter().enumerate().take(me.process as usize) {
        let err = |reason: String| ClusterError::Connect {
            process: j,
            address: address.clone(),
            reason,
        };
        let mut last = String::from("no attempt");
        let mut stream = loop {
            if Instant::now() >= deadline {
                return Err(err(format!("not reachable before the deadline ({last})")));
            }
            let addrs: Vec<_> = match address.to_socket_addrs() {
                Ok(a) => a.collect(),
                Err(e) => return Err(err(format!("cannot resolve the address: {e}"))),
            };
            let mut got = None;
            for a in &addrs {
                let left = deadline.saturating_duration_since(Instant::now());
                let t = left.clamp(Duration::from_millis(10), Duration::from_secs(2));
                match TcpStream::connect_timeout(a, t) {
                    Ok(s) => {
                        got = Some(s);
                        break;
                    }
                    Err(e) => last = e.to_string(),
                }
            }
            match got {
                Some(s) => break s,
                None => std::thread::sleep(Duration::from_millis(100)),
            }
        };
        stream
            .write_all(&me.encode())
            .map_err(|e| err(format!("sending our hello: {e}")))?;
        let theirs = read_hello(&mut stream, deadline)
            .map_err(|e| err(format!("no hello back: {e}")))?
            .ok_or_else(|| err("it is not a heatseek cluster process (bad hello)".into()))?;
        if theirs.process as usize != j {
            return Err(err(format!(
                "it says it is process {}, the host file says {j}",
                theirs.process
            )));
        }
        if let Some(why) = me.mismatch(&theirs) {
            return Err(ClusterError::Mismatch { process: j, why });
        }
        out.push(Some(stream));
    }
    Ok(out)
}

fn accept_higher(
    listener: &TcpListener,
    hosts: &[String],
    me: Hello,
    deadline: Instant,
) -> Result<Vec<Option<TcpStream>>, ClusterError> {
    let my = me.process as usize;
    let n = hosts.len();
    let mut got: Vec<Option<TcpStream>> = (my + 1..n).map(|_| None).collect();
    let io_err = |e: io::Error| ClusterError::Bind {
        address: hosts[my].clone(),
        reason: e.to_string(),
    };
    listener.set_nonblocking(true).map_err(io_err)?;
    while got.iter().any(Option::is_none) {
        if Instant::now() >= deadline {
            let missing: Vec<String> = got
                .iter()
                .enumerate()
                .filter(|(_, s)| s.is_none())
                .map(|(i, _)| (my + 1 + i).to_string())
                .collect();
            let j = my + 1 + got.iter().position(Option::is_none).unwrap_or(0);
            return Err(ClusterError::Connect {
                process: j,
                address: hosts[j].clone(),
                reason: format!(
                    "process(es) {} did not connect to us at {} before the deadline",
                    missing.join(", "),
                    hosts[my]
                ),
            });
        }
        let mut stream = match listener.accept() {
            Ok((s, _)) => s,
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(20));
                continue;
            }
            Err(e) => return Err(io_err(e)),
        };
        if stream.set_nonblocking(false).is_err() {
            continue;
        }
        // A short wait for the hello: a stray client must not hold the others up.
        let hello_by = (Instant::now() + Duration::from_secs(5)).min(deadline);
        let Ok(Some(theirs)) = read_hello(&mut stream, hello_by) else {
            continue; // not one of us
        };
        let j = theirs.process as usize;
        if j <= my || j >= n || got[j - my - 1].is_some() {
            return Err(ClusterError::Mismatch {
                process: j,
                why: format!(
                    "a process calling itself {j} connected to process {my}, which expects only {}..{} (two processes started with the same --process?)",
                    my + 1,
                    n.saturating_sub(1)
                ),
            });
        }
        // Answer first, so that it can report a mismatch too.
        let _ = stream.write_all(&me.encode());
        if let Some(why) = me.mismatch(&theirs) {
            return Err(ClusterError::Mismatch { process: j, why });
        }
        got[j - my - 1] = Some(stream);
    }
    Ok(got)
}
