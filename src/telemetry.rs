//! What the running daemon counts and measures, readable from any thread
//! while it runs (`/metrics`, `/api/status`, the watchdog, the end-of-run
//! summary). Everything here is bounded: counters are atomics, latencies go
//! into fixed-size histograms, the latest result is one slot.

use crate::processed::Processed;
use crate::source::camera::SourceStats;
use arc_swap::ArcSwapOption;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// The pipeline's frame counters.
#[derive(Debug, Default)]
pub struct Counters {
    pub captured: AtomicU64,
    pub skipped: AtomicU64,
    /// Times a camera was lost (reported by the source).
    pub camera_losses: AtomicU64,
    /// Pairs dropped at capture (and inside a live source) because the
    /// pipeline was busy.
    pub dropped: AtomicU64,
    pub failed: AtomicU64,
    /// Results handed to the publishers.
    pub published: AtomicU64,
    /// Failures of sinks already finished (a reload, the end of the run);
    /// `Telemetry::publish_errors` adds those of the running sinks.
    pub publish_errors: AtomicU64,
}

/// A latency histogram of fixed size: 1 us to 10 min at 1% resolution
/// (hdrhistogram, about 40 kB), whatever the length of the run.
#[derive(Debug)]
pub struct Histogram {
    inner: Mutex<Hist>,
}

#[derive(Debug)]
struct Hist {
    h: hdrhistogram::Histogram<u64>,
    sum_us: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Histogram {
            inner: Mutex::new(Hist {
                h: hdrhistogram::Histogram::new_with_bounds(1, 600_000_000, 2)
                    .expect("valid histogram bounds"),
                sum_us: 0,
            }),
        }
    }
}

impl Histogram {
    pub fn record(&self, d: Duration) {
        let us = (d.as_micros() as u64).clamp(1, 600_000_000);
        let mut g = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        g.h.saturating_record(us);
        g.sum_us += us;
    }

    pub fn count(&self) -> u64 {
        self.lock().h.len()
    }

    pub fn sum_ms(&self) -> f64 {
        self.lock().sum_us as f64 / 1000.0
    }

    pub fn mean_ms(&self) -> Option<f64> {
        let g = self.lock();
        (!g.h.is_empty()).then(|| g.sum_us as f64 / g.h.len() as f64 / 1000.0)
    }

    /// The `pct` percentile (0-100), milliseconds; `None` before the first value.
    pub fn percentile_ms(&self, pct: f64) -> Option<f64> {
        let g = self.lock();
        (!g.h.is_empty()).then(|| g.h.value_at_quantile(pct / 100.0) as f64 / 1000.0)
    }

    /// Values at or below each bound (milliseconds): Prometheus' cumulative buckets.
    pub fn cumulative(&self, bounds_ms: &[f64]) -> Vec<u64> {
        let g = self.lock();
        bounds_ms
            .iter()
            .map(|b| g.h.count_between(0, (b * 1000.0) as u64))
            .collect()
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Hist> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// Per-stage latency: each stage's own work on a pair, and the whole way
/// from arrival to the publishers.
#[derive(Debug, Default)]
pub struct StageLatency {
    /// A source that keeps its newest pair: handing it on (decoding it).
    pub fetch: Histogram,
    pub segmentation: Histogram,
    pub analysis: Histogram,
    /// From the later frame's arrival to the result being handed to the sinks.
    pub total: Histogram,
}

/// What one sink did; its queue drops are its own (the pipeline never waits).
#[derive(Debug, Default)]
pub struct SinkStats {
    pub name: String,
    /// `stdout`, `results_file`, `labels`, `overlays`, `recording`, `tcp`, `http`, `mqtt`.
    pub kind: &'static str,
    pub delivered: AtomicU64,
    /// Results dropped from this sink's queue because it fell behind.
    pub dropped: AtomicU64,
    pub errors: AtomicU64,
    /// From the later frame's arrival to this sink having delivered it.
    pub latency: Histogram,
    /// Sink-specific counters (clients, lagged results, broker state...), by name.
    pub extra: Mutex<Vec<(&'static str, Arc<AtomicU64>)>>,
}

impl SinkStats {
    pub fn new(kind: &'static str, name: String) -> Self {
        SinkStats {
            name,
            kind,
            ..Default::default()
        }
    }

    /// Lists a counter of the sink's own in `/metrics` (as
    /// `oresight_sink_<name>`) and in the summary.
    pub fn register(&self, name: &'static str, c: &Arc<AtomicU64>) {
        self.extra
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push((name, c.clone()));
    }

    pub fn extras(&self) -> Vec<(&'static str, u64)> {
        self.extra
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .iter()
            .map(|(n, c)| (*n, c.load(Ordering::Relaxed)))
            .collect()
    }

    pub fn report(&self) -> String {
        let l = |a: &AtomicU64| a.load(Ordering::Relaxed);
        let p99 = self
            .latency
            .percentile_ms(99.0)
            .map_or("-".into(), |v| format!("{v:.0} ms"));
        let mut s = format!(
            "{}: {} delivered (p99 {p99} after arrival), {} dropped (fell behind), {} failed",
            self.name,
            l(&self.delivered),
            l(&self.dropped),
            l(&self.errors)
        );
        for (n, v) in self.extras() {
            s += &format!(", {n} {v}");
        }
        s
    }
}

/// The pipeline's stages, for the watchdog.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    Capture,
    Segmentation,
    Analysis,
    Publisher,
}

impl Stage {
    pub const ALL: [Stage; 4] = [
        Stage::Capture,
        Stage::Segmentation,
        Stage::Analysis,
        Stage::Publisher,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Stage::Capture => "capture",
            Stage::Segmentation => "segmentation",
            Stage::Analysis => "analysis",
            Stage::Publisher => "publisher",
        }
    }
}

/// Since when each stage has been working on its current item (waiting
/// for input is not work): a stage busy far longer than a frame takes is
/// stuck, and the watchdog stops vouching for the daemon.
#[derive(Debug)]
pub struct Progress {
    origin: Instant,
    /// Microseconds since `origin` + 1 when the stage started its item; 0 idle.
    busy_since: [AtomicU64; 4],
}

impl Default for Progress {
    fn default() -> Self {
        Progress {
            origin: Instant::now(),
            busy_since: Default::default(),
        }
    }
}

impl Progress {
    pub fn begin(&self, s: Stage) {
        let t = self.origin.elapsed().as_micros() as u64 + 1;
        self.busy_since[s as usize].store(t, Ordering::Relaxed);
    }

    pub fn end(&self, s: Stage) {
        self.busy_since[s as usize].store(0, Ordering::Relaxed);
    }

    /// How long each stage has been on its current item (zero when idle).
    pub fn busy(&self) -> [(Stage, Duration); 4] {
        let now = self.origin.elapsed().as_micros() as u64 + 1;
        Stage::ALL.map(|s| {
            let t = self.busy_since[s as usize].load(Ordering::Relaxed);
            let d = if t == 0 { 0 } else { now.saturating_sub(t) };
            (s, Duration::from_micros(d))
        })
    }
}

/// A stage that has been on one item longer than `limit`, if any (the
/// watchdog's rule: waiting for frames is fine, hanging on one is not).
pub fn stuck_stage(busy: &[(Stage, Duration)], limit: Duration) -> Option<(Stage, Duration)> {
    busy.iter().copied().find(|(_, d)| *d > limit)
}

/// Everything the daemon counts, shared by the stages and the readers.
#[derive(Debug)]
pub struct Telemetry {
    pub counters: Counters,
    pub latency: StageLatency,
    pub ore: AtomicU64,
    pub pile: AtomicU64,
    pub progress: Progress,
    sinks: Mutex<Vec<Arc<SinkStats>>>,
    cameras: OnceLock<Arc<SourceStats>>,
    latest: ArcSwapOption<Processed>,
    started: Instant,
    /// Microseconds since `started` + 1 of the last captured pair; 0 never.
    last_captured: AtomicU64,
    /// When the last results were published (a rate over a bounded window).
    recent: Mutex<VecDeque<Instant>>,
}

impl Default for Telemetry {
    fn default() -> Self {
        Telemetry {
            counters: Counters::default(),
            latency: StageLatency::default(),
            ore: AtomicU64::new(0),
            pile: AtomicU64::new(0),
            progress: Progress::default(),
            sinks: Mutex::new(Vec::new()),
            cameras: OnceLock::new(),
            latest: ArcSwapOption::empty(),
            started: Instant::now(),
            last_captured: AtomicU64::new(0),
            recent: Mutex::new(VecDeque::new()),
        }
    }
}

/// Results over which `/api/status` computes the rate.
const RATE_WINDOW: usize = 32;

/// Whether the daemon is doing its job: the source delivers and results are fresh.
#[derive(Clone, Debug, PartialEq)]
pub struct Health {
    pub ok: bool,
    pub reason: String,
}

impl Telemetry {
    pub fn uptime(&self) -> Duration {
        self.started.elapsed()
    }

    /// The live source's camera counters, once it exists.
    pub fn set_cameras(&self, s: Arc<SourceStats>) {
        let _ = self.cameras.set(s);
    }

    pub fn cameras(&self) -> Option<&Arc<SourceStats>> {
        self.cameras.get()
    }

    /// The sinks now running (a reload replaces the list).
    pub fn set_sinks(&self, s: Vec<Arc<SinkStats>>) {
        *self.sinks.lock().unwrap_or_else(|p| p.into_inner()) = s;
    }

    /// Takes finished sinks off the list; their failures stay counted.
    pub fn retire_sinks(&self, gone: &[Arc<SinkStats>]) {
        let mut sinks = self.sinks.lock().unwrap_or_else(|p| p.into_inner());
        for g in gone {
            self.counters
                .publish_errors
                .fetch_add(g.errors.load(Ordering::Relaxed), Ordering::Relaxed);
            sinks.retain(|s| !Arc::ptr_eq(s, g));
        }
    }

    /// Failed deliveries of every sink, running and retired.
    pub fn publish_errors(&self) -> u64 {
        let running: u64 = self
            .sinks()
            .iter()
            .map(|s| s.errors.load(Ordering::Relaxed))
            .sum();
        self.counters.publish_errors.load(Ordering::Relaxed) + running
    }

    pub fn sinks(&self) -> Vec<Arc<SinkStats>> {
        self.sinks.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    pub fn captured_now(&self) {
        self.counters.captured.fetch_add(1, Ordering::Relaxed);
        let t = self.started.elapsed().as_micros() as u64 + 1;
        self.last_captured.store(t, Ordering::Relaxed);
    }

    /// Records a result as published: the latest slot, rocks by class, the rate.
    pub fn published_now(&self, p: Arc<Processed>) {
        use crate::result::RockClass;
        let ore = p
            .result
            .regions
            .iter()
            .filter(|r| r.class == RockClass::Ore);
        let ore = ore.count() as u64;
        self.ore.fetch_add(ore, Ordering::Relaxed);
        self.pile
            .fetch_add(p.result.regions.len() as u64 - ore, Ordering::Relaxed);
        self.counters.published.fetch_add(1, Ordering::Relaxed);
        self.latest.store(Some(p));
        let mut r = self.recent.lock().unwrap_or_else(|p| p.into_inner());
        if r.len() == RATE_WINDOW {
            r.pop_front();
        }
        r.push_back(Instant::now());
    }

    pub fn latest(&self) -> Option<Arc<Processed>> {
        self.latest.load_full()
    }

    /// Results per second over the last few results (0 when idle for long).
    pub fn results_per_s(&self) -> f64 {
        let r = self.recent.lock().unwrap_or_else(|p| p.into_inner());
        match (r.front(), r.back()) {
            (Some(a), Some(b)) if r.len() > 1 => {
                let span = b.duration_since(*a).as_secs_f64();
                // A window that ended long ago is no rate now.
                let idle = b.elapsed().as_secs_f64();
                if idle > 5.0 * span.max(0.2) {
                    0.0
                } else {
                    (r.len() - 1) as f64 / span.max(1e-6)
                }
            }
            _ => 0.0,
        }
    }

    pub fn since_last_capture(&self) -> Option<Duration> {
        let t = self.last_captured.load(Ordering::Relaxed);
        (t > 0).then(|| {
            self.started
                .elapsed()
                .saturating_sub(Duration::from_micros(t - 1))
        })
    }

    /// Healthy when the source delivers and the latest result is younger
    /// than `stale_after`; otherwise the reason, for people.
    pub fn health(&self, stale_after: Duration) -> Health {
        let bad = |reason: String| Health { ok: false, reason };
        if let Some(c) = self.cameras() {
            for (name, s) in [("rgb", &c.rgb), ("tof", &c.tof)] {
                if !s.streaming.load(Ordering::Relaxed) {
                    return bad(format!("{name} camera is not streaming"));
                }
            }
        }
        let Some(latest) = self.latest() else {
            return bad(match self.since_last_capture() {
                None => "no frame pair from the source yet".into(),
                Some(_) => "no result yet".into(),
            });
        };
        let age = latest.arrived.elapsed();
        if age > stale_after {
            return bad(format!(
                "the latest result (frame {}) is {:.1} s old",
                latest.result.frame,
                age.as_secs_f64()
            ));
        }
        Health {
            ok: true,
            reason: format!(
                "frame {} {:.1} s ago",
                latest.result.frame,
                age.as_secs_f64()
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_percentiles_and_buckets() {
        let h = Histogram::default();
        assert_eq!(h.percentile_ms(50.0), None);
        for ms in 1..=100 {
            h.record(Duration::from_millis(ms));
        }
        assert_eq!(h.count(), 100);
        let p50 = h.percentile_ms(50.0).unwrap();
        let p99 = h.percentile_ms(99.0).unwrap();
        assert!((p50 - 50.0).abs() <= 1.0, "{p50}");
        assert!((p99 - 99.0).abs() <= 1.5, "{p99}");
        assert_eq!(h.cumulative(&[10.5, 50.5, 1000.0]), vec![10, 50, 100]);
        assert!((h.sum_ms() - 5050.0).abs() < 1.0);
    }

    #[test]
    fn histogram_stays_bounded_over_a_long_run() {
        let h = Histogram::default();
        let before = h.lock().h.distinct_values();
        for us in (1..2_000_000u64).step_by(7) {
            h.record(Duration::from_micros(us * 97));
        }
        assert_eq!(h.lock().h.distinct_values(), before, "no growth");
        assert!(h.percentile_ms(100.0).unwrap() >= 190_000.0);
    }

    #[test]
    fn a_stage_busy_too_long_is_stuck_an_idle_one_is_not() {
        let busy = [
            (Stage::Capture, Duration::ZERO),
            (Stage::Segmentation, Duration::from_millis(300)),
            (Stage::Analysis, Duration::from_secs(40)),
            (Stage::Publisher, Duration::ZERO),
        ];
        assert_eq!(
            stuck_stage(&busy, Duration::from_secs(10)).map(|s| s.0),
            Some(Stage::Analysis)
        );
        assert_eq!(stuck_stage(&busy, Duration::from_secs(60)), None);
        let p = Progress::default();
        p.begin(Stage::Segmentation);
        std::thread::sleep(Duration::from_millis(5));
        assert!(p.busy()[1].1 >= Duration::from_millis(5));
        p.end(Stage::Segmentation);
        assert_eq!(p.busy()[1].1, Duration::ZERO);
    }
}
