//! A bounded queue in front of the compute workers: at most `workers` jobs run at once
//! (each on tokio's blocking pool), at most `queue` more wait; a job beyond that is
//! refused at once (`Busy` → 503 with Retry-After), so memory stays bounded under any
//! load. A job that runs past its deadline answers `Timeout` (→ 503); it keeps its worker
//! until it really ends, so timed-out work cannot pile up beyond the bound either.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use tokio::sync::Semaphore;

/// Why a job gave no answer.
#[derive(Debug, PartialEq, Eq)]
pub enum Refused {
    /// Every worker busy and the queue full.
    Busy,
    /// The deadline passed (waiting plus running).
    Timeout,
    /// The job panicked (a bug; reported as 500).
    Panicked,
}

/// A pool of `workers` with a queue of `queue` places.
pub struct Pool {
    name: &'static str,
    permits: Arc<Semaphore>,
    workers: usize,
    queue: usize,
    in_system: Arc<AtomicUsize>,
    running: Arc<AtomicUsize>,
}

/// Decrements a counter when dropped.
struct Slot(Arc<AtomicUsize>);
impl Drop for Slot {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

impl Pool {
    /// `workers` ≥ 1 jobs at once, `queue` more waiting.
    pub fn new(name: &'static str, workers: usize, queue: usize) -> Pool {
        let workers = workers.max(1);
        Pool {
            name,
            permits: Arc::new(Semaphore::new(workers)),
            workers,
            queue,
            in_system: Arc::new(AtomicUsize::new(0)),
            running: Arc::new(AtomicUsize::new(0)),
        }
    }

    /// The pool's name (a metrics label).
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// Jobs waiting for a worker now.
    pub fn waiting(&self) -> usize {
        self.in_system
            .load(Ordering::SeqCst)
            .saturating_sub(self.running.load(Ordering::SeqCst))
    }

    /// Jobs running now.
    pub fn running(&self) -> usize {
        self.running.load(Ordering::SeqCst)
    }

    /// Workers and queue places.
    pub fn capacity(&self) -> (usize, usize) {
        (self.workers, self.queue)
    }

    /// A place in the system (running or waiting), or `Busy` when workers and queue are
    /// all taken. Taken before a request's upload is read, so at most workers + queue
    /// uploads are held in memory at once.
    pub fn admit(&self) -> Result<Ticket, Refused> {
        let before = self.in_system.fetch_add(1, Ordering::SeqCst);
        let slot = Slot(self.in_system.clone());
        if before >= self.workers + self.queue {
            return Err(Refused::Busy);
        }
        Ok(Ticket {
            slot,
            permits: self.permits.clone(),
            running: self.running.clone(),
            start: Instant::now(),
        })
    }

    /// [`Pool::admit`], then [`Ticket::run`].
    pub async fn run<T, F>(&self, deadline: Option<Duration>, job: F) -> Result<T, Refused>
    where
        T: Send + 'static,
        F: FnOnce() -> T + Send + 'static,
    {
        self.admit()?.run(deadline, job).await
    }
}

/// A place in a [`Pool`], released when the job ends (or the ticket is dropped).
pub struct Ticket {
    slot: Slot,
    permits: Arc<Semaphore>,
    running: Arc<AtomicUsize>,
    start: Instant,
}

impl Ticket {
    /// Runs `job` on a worker, waiting in the queue if needed, within `deadline` of the
    /// admission.
    pub async fn run<T, F>(self, deadline: Option<Duration>, job: F) -> Result<T, Refused>
    where
        T: Send + 'static,
        F: FnOnce() -> T + Send + 'static,
    {
        let Ticket {
            slot,
            permits,
            running,
            start,
        } = self;
        let acquire = permits.acquire_owned();
        let permit = match deadline {
            Some(d) => match tokio::time::timeout(d.saturating_sub(start.elapsed()), acquire).await
            {
                Ok(p) => p,
                Err(_) => return Err(Refused::Timeout),
            },
            None => acquire.await,
        }
        .map_err(|_| Refused::Busy)?;
        running.fetch_add(1, Ordering::SeqCst);
        let running = Slot(running);
        let handle = tokio::task::spawn_blocking(move || {
            // Held until the job ends, even when nobody waits for it any more.
            let _permit = permit;
            let _slot = slot;
            let _running = running;
            job()
        });
        let joined = match deadline {
            Some(d) => {
                let left = d.saturating_sub(start.elapsed());
                match tokio::time::timeout(left, handle).await {
                    Ok(j) => j,
                    Err(_) => return Err(Refused::Timeout),
                }
            }
            None => handle.await,
        };
        joined.map_err(|_| Refused::Panicked)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn excess_is_refused_and_slots_come_back() {
        let pool = Arc::new(Pool::new("t", 1, 1));
        let (tx, rx) = std::sync::mpsc::channel::<()>();
        let p = pool.clone();
        let first = tokio::spawn(async move {
            p.run(None, move || {
                rx.recv().ok();
                1
            })
            .await
        });
        while pool.running() == 0 {
            tokio::time::sleep(Duration::from_millis(1)).await;
        }
        let p = pool.clone();
        let second = tokio::spawn(async move { p.run(None, || 2).await });
        while pool.waiting() == 0 {
            tokio::time::sleep(Duration::from_millis(1)).await;
        }
        assert_eq!(pool.run(None, || 3).await, Err(Refused::Busy));
        tx.send(()).unwrap();
        assert_eq!(first.await.unwrap(), Ok(1));
        assert_eq!(second.await.unwrap(), Ok(2));
        assert_eq!((pool.running(), pool.waiting()), (0, 0));
        assert_eq!(pool.run(None, || 4).await, Ok(4));
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn deadline_answers_timeout_and_keeps_the_worker_until_the_job_ends() {
        let pool = Pool::new("t", 1, 0);
        let r = pool
            .run(Some(Duration::from_millis(20)), || {
                std::thread::sleep(Duration::from_millis(200))
            })
            .await;
        assert_eq!(r, Err(Refused::Timeout));
        assert_eq!(
            pool.running(),
            1,
            "the timed-out job still holds its worker"
        );
        assert_eq!(pool.run(None, || 5).await, Err(Refused::Busy));
        tokio::time::sleep(Duration::from_millis(400)).await;
        assert_eq!(pool.running(), 0);
        assert_eq!(pool.run(None, || 6).await, Ok(6));
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_panic_is_an_error_not_a_crash() {
        let pool = Pool::new("t", 1, 0);
        let r: Result<(), _> = pool.run(None, || panic!("boom")).await;
        assert_eq!(r, Err(Refused::Panicked));
        assert_eq!(pool.run(None, || 7).await, Ok(7));
    }
}
