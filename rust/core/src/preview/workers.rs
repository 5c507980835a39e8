//! The worker threads of a frame: one-message mailboxes and kept threads, so that a frame
//! allocates nothing.

use super::*;

pub(super) type Rows = Vec<[[f32; LANES]; 3]>;

/// One frame's share for a worker: blocks `start..start + take`.
pub(super) struct Job {
    pub(super) data: Arc<Prepared>,
    pub(super) consts: FrameConsts,
    pub(super) start: usize,
    pub(super) take: usize,
    pub(super) nl: usize,
    pub(super) out: Rows,
}

/// A one-message mailbox between two threads: a mutex and a condition variable. Waiting on it
/// allocates nothing (futexes); std's channels allocate a thread's wait context the first time
/// that thread blocks, which could fall in any frame.
pub(super) struct Mailbox<T> {
    /// The message, and whether the mailbox is closed.
    pub(super) slot: Mutex<(Option<T>, bool)>,
    pub(super) changed: Condvar,
}

impl<T> Mailbox<T> {
    pub(super) fn new() -> Mailbox<T> {
        Mailbox { slot: Mutex::new((None, false)), changed: Condvar::new() }
    }

    pub(super) fn lock(&self) -> std::sync::MutexGuard<'_, (Option<T>, bool)> {
        // Nothing panics while holding the lock, so a poisoned one still holds whole data.
        self.slot.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Puts a message once the slot is free; gives it back if the mailbox is closed.
    pub(super) fn put(&self, v: T) -> Result<(), T> {
        let mut g = self.lock();
        while g.0.is_some() && !g.1 {
            g = self.changed.wait(g).unwrap_or_else(|e| e.into_inner());
        }
        if g.1 {
            return Err(v);
        }
        g.0 = Some(v);
        drop(g);
        self.changed.notify_all();
        Ok(())
    }

    /// Takes the message once there is one; None once the mailbox is closed and empty.
    pub(super) fn take(&self) -> Option<T> {
        let mut g = self.lock();
        loop {
            if let Some(v) = g.0.take() {
                drop(g);
                self.changed.notify_all();
                return Some(v);
            }
            if g.1 {
                return None;
            }
            g = self.changed.wait(g).unwrap_or_else(|e| e.into_inner());
        }
    }

    pub(super) fn close(&self) {
        self.lock().1 = true;
        self.changed.notify_all();
    }
}

/// Closes a mailbox when dropped: a worker's mailboxes close with its thread, even by a panic,
/// so a frame neither waits for its reply nor for room to send it more work; it shades that
/// share itself.
pub(super) struct CloseOnDrop<T>(pub(super) Arc<Mailbox<T>>);

impl<T> Drop for CloseOnDrop<T> {
    fn drop(&mut self) {
        self.0.close();
    }
}

/// A kept thread: frames reach it and come back through one-message mailboxes (no allocation
/// per frame; its result buffer goes back and forth).
pub(super) struct Worker {
    pub(super) jobs: Arc<Mailbox<Job>>,
    pub(super) results: Arc<Mailbox<Rows>>,
    pub(super) buffer: Option<Rows>,
    pub(super) pending: Option<(usize, usize)>,
    pub(super) handle: Option<JoinHandle<()>>,
}

impl Worker {
    pub(super) fn start() -> Option<Worker> {
        let (jobs, results) = (Arc::new(Mailbox::<Job>::new()), Arc::new(Mailbox::<Rows>::new()));
        let (job_rx, result_tx) = (CloseOnDrop(Arc::clone(&jobs)), CloseOnDrop(Arc::clone(&results)));
        let handle = std::thread::Builder::new()
            .name("flakelab-preview".into())
            .spawn(move || {
                while let Some(mut job) = job_rx.0.take() {
                    let r = job.start * job.nl..(job.start + job.take) * job.nl;
                    let d = &job.data;
                    shade_blocks(
                        &job.consts,
                        &d.blocks[r.clone()],
                        part(&d.sparkle, r),
                        &d.shade[job.start..job.start + job.take],
                        &mut job.out[..job.take],
                        job.nl,
                    );
                    let Job { data, out, .. } = job;
                    drop(data); // before replying: the next preparation may then change the data in place
                    if result_tx.0.put(out).is_err() {
                        break;
                    }
                }
            })
            .ok()?;
        Some(Worker { jobs, results, buffer: None, pending: None, handle: Some(handle) })
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.jobs.close(); // the thread's loop ends
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
