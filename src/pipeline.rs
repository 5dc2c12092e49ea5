//! The pipeline: capture -> segmentation (rayon pool) -> projection and
//! classification -> publication, one thread per stage, joined by bounded
//! crossbeam channels.
//!
//! Backpressure is explicit. Only the capture stage may drop: a live source
//! must never block the cameras, so when the capture channel is full the
//! oldest pending pair is dropped and counted. A source that is not live
//! (replay without `--realtime`) blocks instead and loses nothing. Stages
//! after capture always block, so a slow publisher slows everything down to
//! the capture channel, where the policy above decides.

use crate::calib::Calibration;
use crate::classify::{classify, ClassifyParams};
use crate::cloud::{self, FloorParams, Plane};
use crate::config::{FloorConfig, FloorMode};
use crate::frame::FramePair;
use crate::publish::{Processed, Sink};
use crate::result::{FloorResult, FrameResult, SCHEMA};
use crate::segment::{self, Segmentation};
use crate::source::{Source, SourceError, Stop};
use crossbeam_channel::{bounded, Receiver, Sender, TrySendError};
use nalgebra::{Point3, Vector3};
use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Capacity of the segmentation -> analysis and analysis -> publisher channels.
pub const STAGE_QUEUE: usize = 2;

#[derive(Debug, Default)]
pub struct Counters {
    pub captured: AtomicU64,
    pub skipped: AtomicU64,
    /// Times a camera was lost (reported by the source).
    pub camera_losses: AtomicU64,
    pub dropped: AtomicU64,
    pub failed: AtomicU64,
    pub published: AtomicU64,
    pub publish_errors: AtomicU64,
}

/// Sends `pair` downstream under the capture policy; returns how many pending
/// pairs were dropped to make room (live) or 0 (waits instead), or `None`
/// when downstream has gone away.
pub fn push_pair<T>(tx: &Sender<T>, drain: &Receiver<T>, mut item: T, live: bool) -> Option<u64> {
    if !live {
        return tx.send(item).ok().map(|_| 0);
    }
    let mut dropped = 0;
    loop {
        match tx.try_send(item) {
            Ok(()) => return Some(dropped),
            Err(TrySendError::Full(back)) => {
                item = back;
                if drain.try_recv().is_ok() {
                    dropped += 1;
                }
            }
            Err(TrySendError::Disconnected(_)) => return None,
        }
    }
}

/// The capture stage: pulls pairs from the source until it ends or `stop`.
pub fn capture_stage(
    mut source: Box<dyn Source>,
    tx: Sender<FramePair>,
    drain: Receiver<FramePair>,
    counters: &Counters,
    stop: &Stop,
) {
    let live = source.is_live();
    let (latest, mut source_dropped) = (source.holds_latest(), 0);
    while !stop.is_set() {
        if latest {
            // The source keeps its newest pair meanwhile: take it only when
            // segmentation is about to be free, so it waits least.
            while !tx.is_empty() && !stop.is_set() {
                std::thread::sleep(Duration::from_millis(1));
            }
        }
        let next = source.next_pair(stop);
        let d = source.dropped();
        if d > source_dropped {
            counters
                .dropped
                .fetch_add(d - source_dropped, Ordering::Relaxed);
            source_dropped = d;
        }
        match next {
            None => break,
            Some(Err(e @ SourceError::CameraLost { .. })) => {
                counters.camera_losses.fetch_add(1, Ordering::Relaxed);
                tracing::warn!("{e}; no results until it is back");
            }
            Some(Err(e)) => {
                counters.skipped.fetch_add(1, Ordering::Relaxed);
                tracing::warn!("skipped {e}");
            }
            Some(Ok(pair)) => {
                counters.captured.fetch_add(1, Ordering::Relaxed);
                match push_pair(&tx, &drain, pair, live) {
                    Some(n) if n > 0 => {
                        counters.dropped.fetch_add(n, Ordering::Relaxed);
                        tracing::debug!("pipeline busy: dropped {n} pending frame pair(s)");
                    }
                    Some(_) => {}
                    None => break,
                }
            }
        }
    }
}

/// How the floor plane is obtained for each frame.
#[derive(Clone, Debug)]
pub enum FloorSource {
    Fixed(Plane),
    /// Marks on the floor: ToF pixel positions, and 3D positions (RGB frame).
    Points {
        px: Vec<[u32; 2]>,
        m: Vec<[f64; 3]>,
    },
    Auto(FloorParams),
}

impl FloorSource {
    pub fn from_config(c: &FloorConfig) -> FloorSource {
        match c.mode {
            FloorMode::Fixed => FloorSource::Fixed(Plane {
                normal: Vector3::from(c.normal.unwrap_or([0.0, 0.0, -1.0])).normalize(),
                d: c.d_m.unwrap_or(1.0),
            }),
            FloorMode::Points => FloorSource::Points {
                px: c.marks_px.clone(),
                m: c.marks_m.clone(),
            },
            FloorMode::Auto => FloorSource::Auto(FloorParams {
                threshold_m: c.ransac_threshold_m,
                iterations: c.ransac_iterations,
                max_tilt_from_prior_rad: 2f64.to_radians(),
                max_shift_from_prior_m: 0.10,
                seed: 0,
            }),
        }
    }
}

/// The floor point under a ToF pixel mark: per axis, the median of the
/// valid points in the 5x5 window around it (ToF frame).
fn mark_point(cloud: &crate::frame::TofCloud, [u, v]: [u32; 2]) -> Option<Point3<f64>> {
    let (w, h) = (cloud.width as i64, cloud.height as i64);
    let mut xs: Vec<[f64; 3]> = Vec::new();
    for dy in -2i64..=2 {
        for dx in -2i64..=2 {
            let (x, y) = (u as i64 + dx, v as i64 + dy);
            if x >= 0 && y >= 0 && x < w && y < h {
                if let Some(p) = cloud.points[(y * w + x) as usize] {
                    xs.push([p.x as f64, p.y as f64, p.z as f64]);
                }
            }
        }
    }
    if xs.len() < 3 {
        return None;
    }
    let med = |k: usize| {
        let mut c: Vec<f64> = xs.iter().map(|p| p[k]).collect();
        c.sort_by(f64::total_cmp);
        c[c.len() / 2]
    };
    Some(Point3::new(med(0), med(1), med(2)))
}

/// The projection + classification stage, with its state across frames
/// (the previous floor plane, the prior of `auto`).
pub struct Analyser {
    pub calibration: Calibration,
    pub floor: FloorSource,
    pub params: ClassifyParams,
    prior: Option<Plane>,
}

impl Analyser {
    pub fn new(calibration: Calibration, floor: FloorSource, params: ClassifyParams) -> Self {
        Analyser {
            calibration,
            floor,
            params,
            prior: None,
        }
    }

    /// This frame's floor plane: `in_rgb` are ToF points in the RGB frame
    /// (all of them, or an even sample: `RgbView::floor_sample`), `cloud`
    /// the ToF cloud the marks are read from.
    pub fn floor_plane(
        &mut self,
        pair: &FramePair,
        cloud: &crate::frame::TofCloud,
        in_rgb: &[Point3<f64>],
    ) -> Result<cloud::FloorFit, String> {
        match &self.floor {
            FloorSource::Fixed(p) => {
                let rms = if in_rgb.is_empty() {
                    0.0
                } else {
                    (in_rgb
                        .iter()
                        .map(|q| p.height(q).powi(2))
                        .filter(|h| *h < 0.02f64.powi(2))
                        .sum::<f64>()
                        / in_rgb.len() as f64)
                        .sqrt()
                };
                Ok(cloud::FloorFit {
                    plane: *p,
                    rms_m: rms,
                    inliers: in_rgb.len(),
                })
            }
            FloorSource::Points { px, m } => {
                // A mark's point is the median of the valid points in the 5x5
                // window around it: one pixel's depth is too noisy to trust.
                let mut pts: Vec<Point3<f64>> = px
                    .iter()
                    .filter_map(|mark| mark_point(cloud, *mark))
                    .map(|p| self.calibration.to_rgb(&p))
                    .collect();
                let with_depth = pts.len();
                pts.extend(m.iter().map(|v| Point3::from(*v)));
                cloud::floor::fit_lsq(&pts).map_err(|e| {
                    format!(
                        "{e} (floor.marks_px: {with_depth} of {} marks have depth; floor.marks_m: {})",
                        px.len(),
                        m.len()
                    )
                })
            }
            FloorSource::Auto(params) => {
                let params = FloorParams {
                    seed: pair.index,
                    ..*params
                };
                let fit = cloud::fit_floor(in_rgb, &params, self.prior.as_ref()).or_else(|e| {
                    // A prior that no longer fits (the rig was moved) must not
                    // lock the floor: fall back to a free fit.
                    if self.prior.is_some() {
                        cloud::fit_floor(in_rgb, &params, None)
                    } else {
                        Err(e)
                    }
                });
                let fit = fit.map_err(|e| e.to_string())?;
                self.prior = Some(fit.plane);
                Ok(fit)
            }
        }
    }

    /// Turns a segmented frame pair into its result and label image.
    pub fn process(&mut self, pair: &FramePair, seg: &Segmentation) -> Processed {
        let (w, h) = pair.rgb.image.dimensions();
        let mut warnings = Vec::new();
        let mut tof = pair.tof.decode();
        let specks = cloud::speckle::drop_isolated(&mut tof);
        tracing::trace!(
            "frame {}: {specks} isolated ToF returns dropped",
            pair.index
        );
        // Every valid point into the RGB frame, once: projection and the
        // floor fit both work there.
        let cloud::RgbView {
            valid,
            floor_sample,
            projected,
        } = cloud::view_from_rgb(&tof, &self.calibration, w, h);
        if valid == 0 {
            warnings.push("ToF frame has no valid points".to_string());
        } else if projected.points.is_empty() {
            warnings.push(format!(
                "calibration maps none of the {valid} ToF points into the {w}x{h} RGB image"
            ));
        }
        let floor = if valid == 0 {
            None
        } else {
            match self.floor_plane(pair, &tof, &floor_sample) {
                Ok(f) => Some(f),
                Err(e) => {
                    warnings.push(e);
                    None
                }
            }
        };
        let (regions, labels) = match &floor {
            Some(f) if !projected.points.is_empty() => {
                let c = classify(seg, &projected, &f.plane, &self.params);
                (c.regions, c.labels)
            }
            _ => (Vec::new(), crate::classify::RockLabels::empty(w, h)),
        };
        for wmsg in &warnings {
            tracing::warn!("frame {}: {wmsg}", pair.index);
        }
        Processed {
            result: FrameResult {
                schema: SCHEMA.into(),
                frame: pair.index,
                rgb_ts_ns: pair.rgb.ts_ns,
                tof_ts_ns: pair.tof.ts_ns,
                latency_ms: 0.0,
                floor: floor.map(|f| FloorResult {
                    normal: f.plane.normal.into(),
                    d_m: f.plane.d,
                    rms_m: f.rms_m,
                }),
                regions,
                warnings,
            },
            width: w,
            height: h,
            labels,
            arrived: pair.arrived,
            pair: None,
        }
    }
}

#[derive(Clone, Debug, Default)]
pub struct Summary {
    pub captured: u64,
    pub skipped: u64,
    pub camera_losses: u64,
    pub dropped: u64,
    pub failed: u64,
    pub published: u64,
    pub publish_errors: u64,
    pub latencies_ms: Vec<f64>,
    pub elapsed: Duration,
}

impl Summary {
    pub fn latency_percentile(&self, pct: f64) -> Option<f64> {
        if self.latencies_ms.is_empty() {
            return None;
        }
        let mut v = self.latencies_ms.clone();
        v.sort_by(f64::total_cmp);
        let k = ((pct / 100.0) * (v.len() - 1) as f64).round() as usize;
        Some(v[k])
    }

    pub fn mean_latency(&self) -> Option<f64> {
        (!self.latencies_ms.is_empty())
            .then(|| self.latencies_ms.iter().sum::<f64>() / self.latencies_ms.len() as f64)
    }

    pub fn fps(&self) -> f64 {
        self.published as f64 / self.elapsed.as_secs_f64().max(1e-9)
    }

    pub fn report(&self) -> String {
        let ms = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.1} ms"));
        format!(
            "frames {} published, {} skipped (unreadable), {} dropped (pipeline busy), {} failed; latency mean {}, p50 {}, p99 {}; {:.2} frames/s over {:.1} s{}",
            self.published,
            self.skipped,
            self.dropped,
            self.failed,
            ms(self.mean_latency()),
            ms(self.latency_percentile(50.0)),
            ms(self.latency_percentile(99.0)),
            self.fps(),
            self.elapsed.as_secs_f64(),
            if self.publish_errors > 0 { format!("; {} publish errors", self.publish_errors) } else { String::new() }
        ) + &if self.camera_losses > 0 { format!("; cameras lost {} time(s)", self.camera_losses) } else { String::new() }
    }
}

pub struct PipelineOptions {
    pub queue_pairs: usize,
    pub segment_threads: usize,
    pub segmenter: Segmenter,
}

/// What the segmentation stage runs.
#[derive(Clone, Copy, Debug)]
pub enum Segmenter {
    /// Mean-shift, embedded-confidence edges and edge-supported merging.
    MeanShift {
        mean_shift: segment::MeanShiftParams,
        merge: segment::MergeParams,
    },
    /// The whole frame as one region (rocks then come from height alone).
    WholeFrame,
}

impl Segmenter {
    pub fn from_config(c: &crate::config::Config) -> Segmenter {
        if c.segment.method == crate::config::SegmentMethod::WholeFrame {
            return Segmenter::WholeFrame;
        }
        Segmenter::MeanShift {
            mean_shift: segment::MeanShiftParams {
                hs: c.segment.hs,
                hr: c.segment.hr,
                min_region: c.segment.min_region,
                mode: c.segment.mode.into(),
            },
            merge: c.edges.merge_params(),
        }
    }

    pub fn run(&self, image: &image::RgbImage) -> Result<Segmentation, segment::SegmentError> {
        match self {
            Segmenter::MeanShift { mean_shift, merge } => {
                segment::segment_merged(image, mean_shift, merge).map(|m| m.segmented.segmentation)
            }
            Segmenter::WholeFrame => Ok(segment::whole_frame(image)),
        }
    }
}

/// Called by the publisher after each frame (progress display).
pub type OnPublished = Box<dyn FnMut(&Processed) + Send>;

/// Runs the whole pipeline until the source ends or `stop` is set.
pub fn run(
    source: Box<dyn Source>,
    analyser: Analyser,
    mut sinks: Vec<Box<dyn Sink>>,
    opts: &PipelineOptions,
    stop: Arc<AtomicBool>,
    mut on_published: OnPublished,
) -> Summary {
    let started = Instant::now();
    let counters = Arc::new(Counters::default());
    let (cap_tx, cap_rx) = bounded::<FramePair>(opts.queue_pairs.max(1));
    let (seg_tx, seg_rx) = bounded::<(FramePair, Segmentation)>(STAGE_QUEUE);
    let (out_tx, out_rx) = bounded::<Processed>(STAGE_QUEUE);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.segment_threads)
        .thread_name(|i| format!("segment-{i}"))
        .build()
        .expect("segmentation thread pool");
    let mut latencies = Vec::new();

    std::thread::scope(|s| {
        let drain = cap_rx.clone();
        let (c, st) = (counters.clone(), Stop::from_flag(stop.clone()));
        // Named threads: per-thread CPU in `top -H` and in the benches.
        let stage = |name: &str| std::thread::Builder::new().name(name.into());
        stage("capture")
            .spawn_scoped(s, move || capture_stage(source, cap_tx, drain, &c, &st))
            .expect("spawn the capture thread");

        let c = counters.clone();
        let segmenter = opts.segmenter;
        stage("segmentation")
            .spawn_scoped(s, move || {
                for pair in cap_rx {
                    match std::panic::catch_unwind(AssertUnwindSafe(|| {
                        pool.install(|| segmenter.run(&pair.rgb.image))
                    })) {
                        Ok(Ok(seg)) => {
                            if seg_tx.send((pair, seg)).is_err() {
                                break;
                            }
                        }
                        Ok(Err(e)) => {
                            c.failed.fetch_add(1, Ordering::Relaxed);
                            tracing::error!(
                                "frame {}: cannot segment: {e}; frame skipped",
                                pair.index
                            );
                        }
                        Err(_) => {
                            c.failed.fetch_add(1, Ordering::Relaxed);
                            tracing::error!(
                                "frame {}: segmentation failed; frame skipped",
                                pair.index
                            );
                        }
                    }
                }
            })
            .expect("spawn a pipeline thread");

        let c = counters.clone();
        let mut analyser = analyser;
        stage("analysis")
            .spawn_scoped(s, move || {
                for (pair, seg) in seg_rx {
                    match std::panic::catch_unwind(AssertUnwindSafe(|| {
                        analyser.process(&pair, &seg)
                    })) {
                        Ok(mut out) => {
                            out.pair = Some(Arc::new(pair));
                            if out_tx.send(out).is_err() {
                                break;
                            }
                        }
                        Err(_) => {
                            c.failed.fetch_add(1, Ordering::Relaxed);
                            tracing::error!("frame {}: analysis failed; frame skipped", pair.index);
                        }
                    }
                }
            })
            .expect("spawn a pipeline thread");

        // The publisher runs on this thread.
        for mut out in out_rx {
            let latency = out.arrived.elapsed().as_secs_f64() * 1000.0;
            out.result.latency_ms = (latency * 10.0).round() / 10.0;
            latencies.push(latency);
            for sink in sinks.iter_mut() {
                if let Err(e) = sink.publish(&out) {
                    counters.publish_errors.fetch_add(1, Ordering::Relaxed);
                    tracing::error!("{e}");
                }
            }
            counters.published.fetch_add(1, Ordering::Relaxed);
            on_published(&out);
        }
    });
    for sink in sinks.iter_mut() {
        if let Err(e) = sink.finish() {
            counters.publish_errors.fetch_add(1, Ordering::Relaxed);
            tracing::error!("{e}");
        }
    }
    Summary {
        captured: counters.captured.load(Ordering::Relaxed),
        skipped: counters.skipped.load(Ordering::Relaxed),
        camera_losses: counters.camera_losses.load(Ordering::Relaxed),
        dropped: counters.dropped.load(Ordering::Relaxed),
        failed: counters.failed.load(Ordering::Relaxed),
        published: counters.published.load(Ordering::Relaxed),
        publish_errors: counters.publish_errors.load(Ordering::Relaxed),
        latencies_ms: latencies,
        elapsed: started.elapsed(),
    }
}
