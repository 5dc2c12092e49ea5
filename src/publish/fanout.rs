//! The publisher stage's fan-out: every sink on its own thread behind its
//! own bounded queue, so no sink can stall the pipeline or another sink.
//!
//! A sink that falls behind loses its oldest waiting results, counted in its
//! `SinkStats`; with `Overflow::Wait` (files in a replay at full speed,
//! where nothing may be lost and nothing is live) the publisher waits
//! instead, as the capture stage does for such a source.

use super::{Processed, Sink};
use crate::telemetry::SinkStats;
use crossbeam_channel::{bounded, Receiver, Sender};
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What a full sink queue does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Overflow {
    /// Drop the oldest waiting result (live sources, network sinks).
    DropOldest,
    /// Wait for the sink (a replay at full speed writing files).
    Wait,
}

/// Results waiting for one sink.
pub const SINK_QUEUE: usize = 8;

struct Worker {
    key: String,
    tx: Sender<Arc<Processed>>,
    drain: Receiver<Arc<Processed>>,
    overflow: Overflow,
    stats: Arc<SinkStats>,
    thread: JoinHandle<()>,
}

/// The running sinks, each under a key naming the config section it was
/// built from (a reload replaces only the sinks whose section changed).
#[derive(Default)]
pub struct Publishers {
    workers: Vec<Worker>,
}

impl Publishers {
    pub fn new() -> Self {
        Publishers::default()
    }

    /// Starts `sink` on a thread of its own, under `key`.
    pub fn add(&mut self, key: &str, mut sink: Box<dyn Sink>, overflow: Overflow) {
        let stats = Arc::new(SinkStats::new(sink.kind(), sink.name()));
        sink.attach(&stats);
        let (tx, rx) = bounded::<Arc<Processed>>(SINK_QUEUE);
        let (s, drain) = (stats.clone(), rx.clone());
        let thread = std::thread::Builder::new()
            .name(format!("sink-{}", sink.kind()))
            .spawn(move || drive(sink.as_mut(), rx, &s))
            .expect("spawn a sink thread");
        self.workers.push(Worker {
            key: key.to_string(),
            tx,
            drain,
            overflow,
            stats,
            thread,
        });
    }

    pub fn is_empty(&self) -> bool {
        self.workers.is_empty()
    }

    pub fn stats(&self) -> Vec<Arc<SinkStats>> {
        self.workers.iter().map(|w| w.stats.clone()).collect()
    }

    /// Hands `p` to every sink's queue; waits only for `Overflow::Wait` sinks.
    pub fn publish(&self, p: &Arc<Processed>) {
        for w in &self.workers {
            let drop_oldest = w.overflow == Overflow::DropOldest;
            if let Some(n) = crate::queue::push(&w.tx, &w.drain, p.clone(), drop_oldest) {
                w.stats.dropped.fetch_add(n, Ordering::Relaxed);
            }
        }
    }

    /// Takes the sink under `key` out (a reload that changed or removed its
    /// section): it gets nothing more, and `Detached::finish` flushes it,
    /// outside any lock the publisher needs.
    pub fn detach(&mut self, key: &str) -> Option<Detached> {
        let i = self.workers.iter().position(|w| w.key == key)?;
        Some(Detached(self.workers.remove(i)))
    }

    /// Closes every queue, lets each sink publish what is waiting and flush,
    /// and waits for them all.
    pub fn finish(self) {
        for w in self.workers {
            close(w);
        }
    }
}

/// A sink taken out of the publishers, still draining its queue.
pub struct Detached(Worker);

impl Detached {
    pub fn stats(&self) -> Arc<SinkStats> {
        self.0.stats.clone()
    }

    /// Lets the sink publish what is queued, flush, and end.
    pub fn finish(self) {
        close(self.0)
    }
}

fn close(w: Worker) {
    let Worker {
        key,
        tx,
        drain,
        thread,
        ..
    } = w;
    drop(tx);
    drop(drain);
    if thread.join().is_err() {
        tracing::error!("sink {key} panicked while finishing");
    }
}

/// A failing sink is logged at its first error and then at most every
/// `ERROR_LOG_EVERY` (a sink failing on every frame must not flood the log).
const ERROR_LOG_EVERY: Duration = Duration::from_secs(10);

/// A sink's thread: publish each result, count, finish when the queue closes.
fn drive(sink: &mut dyn Sink, rx: Receiver<Arc<Processed>>, stats: &SinkStats) {
    let mut last_log: Option<Instant> = None;
    let mut unlogged = 0u64;
    let mut fail = |e: super::PublishError| {
        stats.errors.fetch_add(1, Ordering::Relaxed);
        if last_log.is_none_or(|t| t.elapsed() >= ERROR_LOG_EVERY) {
            let more = if unlogged > 0 {
                format!(" ({unlogged} more failures since the last report)")
            } else {
                String::new()
            };
            tracing::error!("{}{more}", crate::errors::chain(&e));
            last_log = Some(Instant::now());
            unlogged = 0;
        } else {
            unlogged += 1;
        }
    };
    for p in rx {
        match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| sink.publish(&p))) {
            Ok(Ok(())) => {
                stats.delivered.fetch_add(1, Ordering::Relaxed);
                stats.latency.record(p.arrived.elapsed());
            }
            Ok(Err(e)) => fail(e),
            Err(_) => fail(super::PublishError::new(
                sink.name(),
                format!("panicked on frame {}", p.result.frame),
            )),
        }
    }
    if let Err(e) = sink.finish() {
        stats.errors.fetch_add(1, Ordering::Relaxed);
        tracing::error!("{}", crate::errors::chain(&e));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::publish::PublishError;
    use std::sync::Mutex;

    fn processed(frame: u64) -> Arc<Processed> {
        Arc::new(Processed {
            result: crate::result::FrameResult {
                schema: crate::result::SCHEMA.into(),
                build: String::new(),
                frame,
                rgb_ts_ns: 0,
                tof_ts_ns: 0,
                latency_ms: 0.0,
                floor: None,
                regions: Vec::new(),
                warnings: Vec::new(),
                no_depth: Vec::new(),
            },
            width: 2,
            height: 2,
            labels: crate::classify::RockLabels::empty(2, 2),
            arrived: Instant::now(),
            pair: None,
            json: Default::default(),
        })
    }

    /// Records frames; blocks while `gate` is held.
    struct Gated {
        seen: Arc<Mutex<Vec<u64>>>,
        gate: Arc<Mutex<()>>,
    }

    impl Sink for Gated {
        fn name(&self) -> String {
            "gated".into()
        }
        fn publish(&mut self, p: &std::sync::Arc<Processed>) -> Result<(), PublishError> {
            let _g = self.gate.lock().unwrap();
            self.seen.lock().unwrap().push(p.result.frame);
            Ok(())
        }
    }

    #[test]
    fn a_stuck_sink_drops_its_oldest_and_stalls_nobody() {
        let gate = Arc::new(Mutex::new(()));
        let held = gate.lock().unwrap();
        let stuck = Arc::<Mutex<Vec<u64>>>::default();
        let fast = Arc::<Mutex<Vec<u64>>>::default();
        let mut p = Publishers::new();
        let g = Gated {
            seen: stuck.clone(),
            gate: gate.clone(),
        };
        p.add("stuck", Box::new(g), Overflow::DropOldest);
        let f = Gated {
            seen: fast.clone(),
            gate: Arc::default(),
        };
        p.add("fast", Box::new(f), Overflow::DropOldest);
        for i in 0..100 {
            p.publish(&processed(i));
            // A pace the free sink keeps up with.
            std::thread::sleep(Duration::from_millis(1));
        }
        // Publishing 100 results returned while one sink is blocked.
        let dropped = p.stats()[0].dropped.load(Ordering::Relaxed);
        assert!(dropped >= 100 - SINK_QUEUE as u64 - 1, "{dropped}");
        drop(held);
        let stats = p.stats();
        p.finish();
        assert_eq!(*fast.lock().unwrap(), (0..100).collect::<Vec<_>>());
        let seen = stuck.lock().unwrap().clone();
        assert_eq!(seen.len() as u64 + dropped, 100);
        assert_eq!(seen.last(), Some(&99), "the newest results survive");
        assert_eq!(
            stats[0].delivered.load(Ordering::Relaxed),
            seen.len() as u64
        );
    }

    #[test]
    fn a_waiting_sink_loses_nothing() {
        let seen = Arc::<Mutex<Vec<u64>>>::default();
        let mut p = Publishers::new();
        let s = Gated {
            seen: seen.clone(),
            gate: Arc::default(),
        };
        p.add("files", Box::new(s), Overflow::Wait);
        for i in 0..50 {
            p.publish(&processed(i));
        }
        p.finish();
        assert_eq!(*seen.lock().unwrap(), (0..50).collect::<Vec<_>>());
    }
}
