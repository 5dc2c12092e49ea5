//! Backpressure: a live source drops (and counts) when downstream is slow and
//! is never blocked; a replay source waits and loses nothing.

use crossbeam_channel::bounded;
use nalgebra::{Matrix3, Rotation3, Vector3};
use oresight::calib::Calibration;
use oresight::classify::ClassifyParams;
use oresight::frame::{FramePair, RgbFrame, TofFrame, TofScale};
use oresight::pipeline::{self, capture_stage, Analyser, Analysis, FloorSource, PipelineOptions};
use oresight::publish::{Processed, PublishError, Sink};
use oresight::recording::{RecordingMeta, RgbPixelFormat};
use oresight::source::{Source, SourceError, Stop};
use oresight::telemetry::Telemetry;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A source of small in-memory pairs, as fast as it is asked.
struct Burst {
    left: u64,
    next: u64,
    live: bool,
}

/// The metadata every `Burst` pair carries: a 16x12 RGB and a 4x3 ToF camera.
fn burst_meta() -> &'static RecordingMeta {
    static META: std::sync::OnceLock<RecordingMeta> = std::sync::OnceLock::new();
    META.get_or_init(|| {
        let mut m = oresight::sim::recording_meta("burst", RgbPixelFormat::RGB8, 1);
        (
            m.rgb.camera.width,
            m.rgb.camera.height,
            m.tof.camera.width,
            m.tof.camera.height,
        ) = (16, 12, 4, 3);
        m
    })
}

impl Source for Burst {
    fn meta(&self) -> &RecordingMeta {
        burst_meta()
    }

    fn next_pair(&mut self, _stop: &Stop) -> Option<Result<FramePair, SourceError>> {
        if self.left == 0 {
            return None;
        }
        self.left -= 1;
        self.next += 1;
        let scale = TofScale::default();
        Some(Ok(FramePair {
            index: self.next - 1,
            rgb: RgbFrame {
                frame_id: self.next - 1,
                ts_ns: self.next * 1000,
                image: image::RgbImage::new(16, 12),
            },
            tof: TofFrame {
                frame_id: self.next - 1,
                ts_ns: self.next * 1000,
                width: 4,
                height: 3,
                raw: vec![[0, 0, scale.invalid_raw, 0]; 12],
                scale,
            },
            arrived: Instant::now(),
            meta: Arc::new(burst_meta().clone()),
        }))
    }
    fn is_live(&self) -> bool {
        self.live
    }
}

/// Runs the capture stage over 60 pairs into a queue of 2 whose consumer
/// takes nothing until its gate opens (at once, or only after the capture
/// stage has returned): the indices of the pairs consumed, and the count
/// dropped.
fn capture_into_a_stalled_queue(live: bool, open_gate_first: bool) -> (Vec<u64>, u64) {
    let (tx, rx) = bounded(2);
    let drain = rx.clone();
    let telemetry = Telemetry::default();
    let counters = &telemetry.counters;
    let stop = Stop::new();
    let (gate_tx, gate_rx) = bounded::<()>(1);
    let consumer = std::thread::spawn(move || {
        gate_rx.recv().unwrap();
        let mut got = Vec::new();
        for pair in rx.iter() {
            let pair: FramePair = pair;
            std::thread::sleep(Duration::from_millis(2));
            got.push(pair.index);
        }
        got
    });
    if open_gate_first {
        gate_tx.send(()).unwrap();
    }
    let (done_tx, done_rx) = bounded::<()>(1);
    let returned = std::thread::scope(|s| {
        s.spawn(|| {
            let source = Burst {
                left: 60,
                next: 0,
                live,
            };
            capture_stage(Box::new(source), tx, drain, &telemetry, &stop);
            done_tx.send(()).unwrap();
        });
        // A capture stage that waits for this consumer never returns: a
        // failure, reported after a minute rather than a hung test.
        let returned = done_rx.recv_timeout(Duration::from_secs(60)).is_ok();
        if !open_gate_first {
            gate_tx.send(()).unwrap();
        }
        returned
    });
    assert!(
        returned,
        "the capture stage waited for a consumer that took nothing"
    );
    let got = consumer.join().unwrap();
    assert_eq!(counters.captured.load(Ordering::Relaxed), 60);
    (got, counters.dropped.load(Ordering::Relaxed))
}

/// A live source never waits for downstream: the capture stage goes
/// through all 60 pairs while the consumer takes none (a source that
/// waited would never return), keeps the newest 2 and counts the rest.
#[test]
fn live_source_drops_oldest_and_counts() {
    let (got, dropped) = capture_into_a_stalled_queue(true, false);
    assert_eq!(got, vec![58, 59], "the newest pairs are kept");
    assert_eq!(dropped, 58);
}

#[test]
fn replay_source_waits_and_loses_nothing() {
    let (got, dropped) = capture_into_a_stalled_queue(false, true);
    assert_eq!(dropped, 0);
    assert_eq!(got, (0..60).collect::<Vec<_>>());
}

/// A live source that keeps its newest pair, like the camera source: every
/// call stands for one decode; pairs that "arrived" between calls (one per
/// millisecond) are counted as its own drops.
struct Newest {
    decoded: Arc<std::sync::atomic::AtomicU64>,
    dropped: u64,
    last: Instant,
    left: u64,
}

impl Source for Newest {
    fn meta(&self) -> &RecordingMeta {
        burst_meta()
    }

    fn next_pair(&mut self, stop: &Stop) -> Option<Result<FramePair, SourceError>> {
        if self.left == 0 {
            return None;
        }
        self.left -= 1;
        let arrived = self.last.elapsed().as_millis() as u64;
        self.dropped += arrived.saturating_sub(1);
        self.last = Instant::now();
        self.decoded.fetch_add(1, Ordering::Relaxed);
        let mut b = Burst {
            left: 1,
            next: 0,
            live: true,
        };
        b.next_pair(stop)
    }
    fn is_live(&self) -> bool {
        true
    }
    fn holds_latest(&self) -> bool {
        true
    }
    fn dropped(&self) -> u64 {
        self.dropped
    }
}

#[test]
fn a_source_keeping_its_newest_pair_is_asked_only_when_there_is_room() {
    let (tx, rx) = bounded(2);
    let drain = rx.clone();
    let telemetry = Telemetry::default();
    let counters = &telemetry.counters;
    let decoded = Arc::new(std::sync::atomic::AtomicU64::new(0));
    let consumer = std::thread::spawn(move || {
        let mut got = 0u64;
        for _ in rx {
            std::thread::sleep(Duration::from_millis(20));
            got += 1;
        }
        got
    });
    let source = Newest {
        decoded: decoded.clone(),
        dropped: 0,
        last: Instant::now(),
        left: 15,
    };
    capture_stage(Box::new(source), tx, drain, &telemetry, &Stop::new());
    let got = consumer.join().unwrap();
    // Asked only when the queue was empty: nothing it decoded was dropped
    // at the queue, and what it replaced meanwhile is counted as dropped.
    assert_eq!(got, 15, "every pair decoded was consumed");
    assert_eq!(decoded.load(Ordering::Relaxed), 15);
    assert!(
        counters.dropped.load(Ordering::Relaxed) >= 14 * 15,
        "the source's own drops are counted: {}",
        counters.dropped.load(Ordering::Relaxed)
    );
}

#[test]
fn drop_policy_keeps_the_newest_pairs() {
    let (tx, rx) = bounded::<u32>(2);
    for i in 0..5 {
        pipeline::push_pair(&tx, &rx, i, true).unwrap();
    }
    assert_eq!(rx.try_iter().collect::<Vec<_>>(), vec![3, 4]);
}

struct SlowSink {
    seen: Arc<Mutex<Vec<u64>>>,
}

impl Sink for SlowSink {
    fn name(&self) -> String {
        "slow".into()
    }
    fn publish(&mut self, f: &std::sync::Arc<Processed>) -> Result<(), PublishError> {
        std::thread::sleep(Duration::from_millis(4));
        self.seen.lock().unwrap().push(f.result.frame);
        Ok(())
    }
}

struct FailingSink;

impl Sink for FailingSink {
    fn name(&self) -> String {
        "failing".into()
    }
    fn publish(&mut self, _: &std::sync::Arc<Processed>) -> Result<(), PublishError> {
        Err(PublishError::new(self.name(), "client went away"))
    }
}

fn analyser() -> Analyser {
    analyser_with(Rotation3::identity())
}

/// An analyser for the 16x12 test frames, with the rig rotated by `r`.
fn analyser_with(r: Rotation3<f64>) -> Analyser {
    let k = Matrix3::new(20.0, 0.0, 8.0, 0.0, 20.0, 6.0, 0.0, 0.0, 1.0);
    let cal = Calibration::new(k, [0.0; 5], r, Vector3::zeros());
    Analyser::new(
        cal,
        FloorSource::from_config(&Default::default()),
        ClassifyParams::default(),
    )
}

/// The whole pipeline (whole-frame segmenter, queues of 2, one
/// segmentation thread) over `pairs` in-memory pairs into `sinks`.
fn run_burst(
    pairs: u64,
    live: bool,
    analysis: impl Analysis,
    sinks: Vec<Box<dyn Sink>>,
) -> pipeline::Summary {
    let opts = PipelineOptions {
        queue_pairs: 2,
        segment_threads: 1,
        segmenter: pipeline::Segmenter::WholeFrame,
    };
    let source = Burst {
        left: pairs,
        next: 0,
        live,
    };
    pipeline::run(
        Box::new(source),
        analysis,
        sinks,
        &opts,
        Arc::new(AtomicBool::new(false)),
        Box::new(|_| {}),
    )
}

fn run_pipeline(live: bool) -> (pipeline::Summary, Vec<u64>) {
    let seen = Arc::new(Mutex::new(Vec::new()));
    let sinks: Vec<Box<dyn Sink>> = vec![
        Box::new(FailingSink),
        Box::new(SlowSink { seen: seen.clone() }),
    ];
    let summary = run_burst(80, live, analyser(), sinks);
    let seen = seen.lock().unwrap().clone();
    (summary, seen)
}

#[test]
fn whole_pipeline_live_drops_at_capture_only() {
    let (s, seen) = run_pipeline(true);
    assert!(s.dropped > 0);
    assert_eq!(s.published + s.dropped, 80, "{s:?}");
    // The slow sink falls behind on its own queue: what it missed is its
    // own count, and the failing sink beside it saw every result.
    let slow = s.sinks.iter().find(|f| f.name == "slow").unwrap();
    assert_eq!(seen.len() as u64 + slow.dropped, s.published, "{s:?}");
    assert_eq!(slow.delivered, seen.len() as u64);
    assert!(seen.windows(2).all(|w| w[0] < w[1]), "frames stay in order");
    let failing = s.sinks.iter().find(|f| f.name == "failing").unwrap();
    assert_eq!(
        s.publish_errors + failing.dropped,
        s.published,
        "a failing sink is counted, and does not stop the others"
    );
    assert!(s.publish_errors > 0);
}

#[test]
fn whole_pipeline_replay_publishes_every_pair() {
    let (s, seen) = run_pipeline(false);
    assert_eq!(s.dropped, 0);
    assert_eq!(seen, (0..80).collect::<Vec<_>>());
    assert_eq!(s.latency_count, 80);
}

#[test]
fn frame_without_valid_points_gives_empty_result_and_warning() {
    let mut a = analyser();
    let pair = one_pair();
    let seg = oresight::segment::whole_frame(&pair.rgb.image);
    let out = a.process(&pair, &seg);
    assert!(out.result.regions.is_empty());
    assert!(out.result.floor.is_none());
    assert!(
        out.result
            .warnings
            .iter()
            .any(|w| w.contains("no valid points")),
        "{:?}",
        out.result.warnings
    );
    assert!(out.labels.ids.iter().all(|&l| l == 0));
}

#[test]
fn calibration_mapping_nothing_gives_empty_result_and_warning() {
    // A rig turned half a turn: every ToF point lands behind the RGB camera.
    let mut a = analyser_with(Rotation3::from_euler_angles(std::f64::consts::PI, 0.0, 0.0));
    let mut pair = one_pair();
    let s = pair.tof.scale;
    pair.tof.raw = (0..12)
        .map(|i| {
            [
                s.encode_mm(0, (i % 4) as f32 * 100.0),
                s.encode_mm(1, (i / 4) as f32 * 100.0),
                s.encode_mm(2, 4000.0),
                100,
            ]
        })
        .collect();
    let seg = oresight::segment::whole_frame(&pair.rgb.image);
    let out = a.process(&pair, &seg);
    assert!(out.result.regions.is_empty());
    assert!(
        out.result
            .warnings
            .iter()
            .any(|w| w.contains("maps none of the 12 ToF points")),
        "{:?}",
        out.result.warnings
    );
}

fn one_pair() -> FramePair {
    Burst {
        left: 1,
        next: 0,
        live: false,
    }
    .next_pair(&Stop::new())
    .unwrap()
    .unwrap()
}

/// Publishes fine; fails to flush at the end (a full disk at close).
struct FailsToFinish {
    published: Arc<Mutex<u64>>,
}

impl Sink for FailsToFinish {
    fn name(&self) -> String {
        "fails to finish".into()
    }
    fn publish(&mut self, _: &std::sync::Arc<Processed>) -> Result<(), PublishError> {
        *self.published.lock().unwrap() += 1;
        Ok(())
    }
    fn finish(&mut self) -> Result<(), PublishError> {
        Err(PublishError::new(self.name(), "no space left on device"))
    }
}

#[test]
fn a_sink_whose_finish_fails_is_counted_and_the_others_finish() {
    let published = Arc::new(Mutex::new(0));
    let seen = Arc::new(Mutex::new(Vec::new()));
    let sinks: Vec<Box<dyn Sink>> = vec![
        Box::new(FailsToFinish {
            published: published.clone(),
        }),
        Box::new(SlowSink { seen: seen.clone() }),
    ];
    let s = run_burst(10, false, analyser(), sinks);
    assert_eq!(
        *published.lock().unwrap(),
        10,
        "every result reached it first"
    );
    assert_eq!(
        seen.lock().unwrap().len(),
        10,
        "the other sink finished its queue"
    );
    assert_eq!(
        s.publish_errors, 1,
        "the failed flush is one publish error: {s:?}"
    );
    let f = s
        .sinks
        .iter()
        .find(|f| f.name == "fails to finish")
        .unwrap();
    assert_eq!((f.delivered, f.errors), (10, 1));
}

/// The real analysis, except that it panics on the pair `broken`: a
/// defect that only one frame's content triggers.
struct PanicsOn {
    inner: Analyser,
    broken: u64,
}

impl Analysis for PanicsOn {
    fn process(&mut self, pair: &FramePair, seg: &oresight::segment::Segmentation) -> Processed {
        assert_ne!(pair.index, self.broken, "a defect on this pair");
        self.inner.process(pair, seg)
    }
    fn retune(&mut self, t: &oresight::pipeline::AnalysisTuning) {
        self.inner.retune(t)
    }
    fn tuning(&self) -> oresight::pipeline::AnalysisTuning {
        self.inner.tuning()
    }
}

/// A stage that panics on one pair counts it as failed, and the pipeline
/// goes on with the next pairs: all the others are published, in order.
#[test]
fn a_stage_that_panics_on_one_pair_fails_that_pair_only() {
    let seen = Arc::new(Mutex::new(Vec::new()));
    let s = run_burst(
        10,
        false,
        PanicsOn {
            inner: analyser(),
            broken: 4,
        },
        vec![Box::new(SlowSink { seen: seen.clone() })],
    );
    assert_eq!(s.failed, 1, "{s:?}");
    assert_eq!(s.published, 9, "{s:?}");
    assert_eq!(*seen.lock().unwrap(), vec![0, 1, 2, 3, 5, 6, 7, 8, 9]);
}
