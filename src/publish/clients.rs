//! Per-client queues of the network sinks (TCP lines, server-sent events):
//! each client has its own bounded queue; when it is full the oldest line
//! goes, counted at once, whether or not the client ever reads again. The
//! sink's `publish` only pushes, so no client can hold it up.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, Weak};
use tokio::sync::Notify;

/// The clients of one sink.
pub struct Clients {
    queues: Mutex<Vec<Weak<ClientQueue>>>,
    cap: usize,
    /// Lines dropped from any client's queue.
    pub lagged: Arc<AtomicU64>,
    closed: AtomicBool,
}

/// One client's lines, oldest first.
pub struct ClientQueue {
    q: Mutex<VecDeque<Arc<str>>>,
    notify: Notify,
    cap: usize,
    lagged: Arc<AtomicU64>,
    closed: AtomicBool,
}

impl Clients {
    pub fn new(cap: usize) -> Self {
        Clients {
            queues: Mutex::new(Vec::new()),
            cap: cap.max(1),
            lagged: Arc::default(),
            closed: AtomicBool::new(false),
        }
    }

    /// A queue for a new client; it gets every line sent from now on.
    /// The client is gone when its queue is dropped.
    pub fn join(&self) -> Arc<ClientQueue> {
        let q = Arc::new(ClientQueue {
            q: Mutex::new(VecDeque::with_capacity(self.cap)),
            notify: Notify::new(),
            cap: self.cap,
            lagged: self.lagged.clone(),
            closed: AtomicBool::new(self.closed.load(Ordering::Relaxed)),
        });
        self.lock().push(Arc::downgrade(&q));
        q
    }

    /// Queues `line` for every client.
    pub fn send(&self, line: Arc<str>) {
        let mut queues = self.lock();
        queues.retain(|w| match w.upgrade() {
            Some(q) => {
                q.push(line.clone());
                true
            }
            None => false,
        });
    }

    /// No more lines: each client takes what is queued, then ends.
    pub fn close(&self) {
        self.closed.store(true, Ordering::Relaxed);
        for q in self.lock().iter().filter_map(Weak::upgrade) {
            q.closed.store(true, Ordering::Relaxed);
            q.notify.notify_one();
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<Weak<ClientQueue>>> {
        self.queues.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl ClientQueue {
    fn push(&self, line: Arc<str>) {
        {
            let mut q = self.q.lock().unwrap_or_else(|e| e.into_inner());
            if q.len() == self.cap {
                q.pop_front();
                self.lagged.fetch_add(1, Ordering::Relaxed);
            }
            q.push_back(line);
        }
        self.notify.notify_one();
    }

    /// The next line, waiting for one; `None` once closed and empty.
    pub async fn next(&self) -> Option<Arc<str>> {
        loop {
            if let Some(l) = self.q.lock().unwrap_or_else(|e| e.into_inner()).pop_front() {
                return Some(l);
            }
            if self.closed.load(Ordering::Relaxed) {
                return None;
            }
            // A push between the check and here leaves a permit: no lost wake-up.
            self.notify.notified().await;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_client_that_never_reads_loses_its_oldest_counted_at_once() {
        let c = Clients::new(3);
        let (slow, fast) = (c.join(), c.join());
        let rt = tokio::runtime::Builder::new_current_thread()
            .build()
            .unwrap();
        let mut fast_got = Vec::new();
        for i in 0..10 {
            c.send(i.to_string().into());
            fast_got.push(rt.block_on(fast.next()).unwrap().to_string());
        }
        assert_eq!(
            c.lagged.load(Ordering::Relaxed),
            7,
            "counted without the client reading"
        );
        c.close();
        let mut slow_got = Vec::new();
        while let Some(l) = rt.block_on(slow.next()) {
            slow_got.push(l.to_string());
        }
        assert_eq!(slow_got, ["7", "8", "9"], "the newest survive");
        assert_eq!(fast_got.len(), 10);
        drop(slow);
        c.send("x".into());
        assert_eq!(c.lock().len(), 1, "a gone client is forgotten");
    }
}
