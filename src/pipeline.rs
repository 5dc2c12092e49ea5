//! The pipeline: capture -> segmentation (rayon pool) -> projection and
//! classification -> publication, one thread per stage, joined by bounded
//! crossbeam channels.
//!
//! Backpressure is explicit. Inside the pipeline only the capture stage may
//! drop: a live source must never block the cameras, so when the capture
//! channel is full the oldest pending pair is dropped and counted. A source
//! that is not live (replay without `--realtime`) blocks instead and loses
//! nothing. Segmentation and analysis always block on a full channel. The
//! publisher hands each result to every sink's own queue (`publish::fanout`):
//! a slow sink loses its own oldest results and slows nobody.
//!
//! Reload: the segmentation and analysis settings are read per frame from
//! a `Tuning` that `daemon` swaps; the sinks are swapped under their lock.

use crate::calib::rays::{fit_rays, TofRays};
use crate::calib::Calibration;
use crate::classify::relief::FLOOR_BAND_M;
use crate::classify::{classify, ClassifyParams};
use crate::cloud::no_depth::{no_depth_patches, NoDepthParams, NoDepthPatch};
use crate::cloud::{self, FloorParams, Plane};
use crate::config::{FloorConfig, FloorMode};
use crate::frame::FramePair;
use crate::publish::{Overflow, Processed, Publishers, Sink};
use crate::result::{FloorResult, FrameResult, NoDepthResult, SCHEMA};
use crate::segment::{self, Segmentation};
use crate::source::{Source, SourceError, Stop};
pub use crate::telemetry::Counters;
use crate::telemetry::{Stage, Telemetry};
use arc_swap::ArcSwap;
use crossbeam_channel::{bounded, Receiver, Sender};
use nalgebra::{Point3, Vector3};
use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A patch without depth this much on or beside listed regions (within
/// `NO_DEPTH_BESIDE_PX`) is part of a rock the result has
/// (`Analyser::no_depth`).
const NO_DEPTH_ON_REGION: f64 = 0.5;
/// A region's flank grazing to the ToF camera is a strip of a few
/// centimetres along its outline: 16 px is 5-6 cm at 6 m.
const NO_DEPTH_BESIDE_PX: u32 = 16;
/// A patch this much inside `classify.no_depth_ignore_px` is expected.
const NO_DEPTH_IGNORED: f64 = 0.5;

/// Capacity of the segmentation -> analysis and analysis -> publisher channels.
pub const STAGE_QUEUE: usize = 2;

/// Sends `pair` downstream under the capture policy (`queue::push`: a live
/// source drops the oldest, any other waits).
pub fn push_pair<T>(tx: &Sender<T>, drain: &Receiver<T>, item: T, live: bool) -> Option<u64> {
    crate::queue::push(tx, drain, item, live)
}

/// The capture stage: pulls pairs from the source until it ends or `stop`.
pub fn capture_stage(
    mut source: Box<dyn Source>,
    tx: Sender<FramePair>,
    drain: Receiver<FramePair>,
    telemetry: &Telemetry,
    stop: &Stop,
) {
    let counters = &telemetry.counters;
    let progress = &telemetry.progress;
    let live = source.is_live();
    let (latest, mut source_dropped) = (source.holds_latest(), 0);
    while !stop.is_set() {
        if latest {
            // The source keeps its newest pair meanwhile: take it only when
            // the pair in flight is about to leave analysis, so it waits
            // least and the two do not share the cores.
            while !tx.is_empty() && !stop.is_set() {
                std::thread::sleep(Duration::from_millis(1));
            }
            if wait_for_pipeline(telemetry, stop) {
                break;
            }
        }
        let began = Instant::now();
        // Waiting for a camera is not work: only reading a recording's
        // files is (`next_pair` of a replay), which the watchdog may judge.
        if !live {
            progress.begin(Stage::Capture);
        }
        let next = source.next_pair(stop);
        progress.end(Stage::Capture);
        if latest {
            telemetry.latency.fetch.record(began.elapsed());
        }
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
                tracing::warn!("skipped {}", crate::errors::chain(&e));
            }
            Some(Ok(pair)) => {
                telemetry.captured_now();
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

/// Sleeps until `fetch_wait` says the next pair should be fetched, asking
/// again after each sleep (a pair slower than typical is waited out too);
/// true if stopped meanwhile.
fn wait_for_pipeline(telemetry: &Telemetry, stop: &Stop) -> bool {
    let l = &telemetry.latency;
    let ms = |h: &crate::telemetry::Histogram| {
        h.percentile_ms(50.0)
            .map(|v| Duration::from_secs_f64(v / 1000.0))
    };
    loop {
        let busy = telemetry.progress.busy();
        let wait = fetch_wait(
            InFlight {
                segmenting: busy[Stage::Segmentation as usize].1,
                analysing: busy[Stage::Analysis as usize].1,
            },
            Typical {
                segmentation: ms(&l.segmentation),
                analysis: ms(&l.analysis),
                fetch: ms(&l.fetch),
            },
        );
        if wait.is_zero() {
            return false;
        }
        if stop.sleep(wait) {
            return true;
        }
    }
}

/// Where the pair in flight is: how long segmentation and analysis have
/// each been on their current pair (zero when idle).
#[derive(Clone, Copy, Debug)]
pub struct InFlight {
    pub segmenting: Duration,
    pub analysing: Duration,
}

/// The stages' typical (median) times so far; `None` until measured.
#[derive(Clone, Copy, Debug)]
pub struct Typical {
    pub segmentation: Option<Duration>,
    pub analysis: Option<Duration>,
    pub fetch: Option<Duration>,
}

/// Until the stages' times are known, how often to look whether the
/// pipeline has become free.
const POLL_FREE: Duration = Duration::from_millis(1);

/// How much longer a source that keeps its newest pair should wait before
/// handing it on: until the pair in flight is about to leave analysis (its
/// typical remaining time less the typical fetch). On two cores a pair
/// segmented while the one before it is analysed only slows both down (each
/// stage spreads over both cores), so one pair in flight gives the newest
/// result soonest at about the same rate. Until every time is known, a
/// short poll while anything is in flight: the first pairs go one at a
/// time too (when they went at once, the first four results of a 30 s
/// replay were its p99). Nothing in flight: no wait.
pub fn fetch_wait(now: InFlight, typical: Typical) -> Duration {
    let idle = now.segmenting.is_zero() && now.analysing.is_zero();
    let (Some(s), Some(a), Some(f)) = (typical.segmentation, typical.analysis, typical.fetch)
    else {
        return if idle { Duration::ZERO } else { POLL_FREE };
    };
    let remaining = if !now.segmenting.is_zero() {
        s.saturating_sub(now.segmenting) + a
    } else if !now.analysing.is_zero() {
        a.saturating_sub(now.analysing)
    } else {
        Duration::ZERO
    };
    remaining.saturating_sub(f)
}

/// Why a frame has no floor plane.
#[derive(Debug, thiserror::Error)]
pub enum FloorPlaneError {
    #[error(transparent)]
    Fit(#[from] cloud::FloorError),
    #[error(
        "floor.marks_px: {with_depth} of {marks_px} marks have depth; floor.marks_m: {marks_m}"
    )]
    Marks {
        with_depth: usize,
        marks_px: usize,
        marks_m: usize,
        source: cloud::FloorError,
    },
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
/// (the previous floor plane, the prior of `auto`; the ToF camera's rays).
pub struct Analyser {
    pub calibration: Calibration,
    pub floor: FloorSource,
    pub params: ClassifyParams,
    prior: Option<Plane>,
    /// Fitted to the first cloud that allows it: the lens does not change,
    /// and the rays place the pixels that return nothing.
    rays: Option<TofRays>,
}

/// What the analysis stage does with one segmented pair. The daemon's is
/// `Analyser`; the stage needs only these steps, so its failure paths can
/// be driven by an analysis that fails on purpose.
pub trait Analysis: Send {
    fn process(&mut self, pair: &FramePair, seg: &Segmentation) -> Processed;
    fn retune(&mut self, t: &AnalysisTuning);
    /// The calibration, floor and classification it runs with now.
    fn tuning(&self) -> AnalysisTuning;
}

impl Analysis for Analyser {
    fn process(&mut self, pair: &FramePair, seg: &Segmentation) -> Processed {
        Analyser::process(self, pair, seg)
    }
    fn retune(&mut self, t: &AnalysisTuning) {
        Analyser::retune(self, t)
    }
    fn tuning(&self) -> AnalysisTuning {
        AnalysisTuning {
            calibration: self.calibration,
            floor: self.floor.clone(),
            params: self.params.clone(),
        }
    }
}

impl Analyser {
    pub fn new(calibration: Calibration, floor: FloorSource, params: ClassifyParams) -> Self {
        Analyser {
            calibration,
            floor,
            params,
            prior: None,
            rays: None,
        }
    }

    /// New settings from a reload. The `auto` floor keeps its prior unless
    /// the calibration changed (the prior is in the RGB frame it defines).
    pub fn retune(&mut self, t: &AnalysisTuning) {
        if t.calibration != self.calibration {
            self.prior = None;
        }
        self.calibration = t.calibration;
        self.floor = t.floor.clone();
        self.params = t.params.clone();
    }

    /// This frame's floor plane: `in_rgb` are ToF points in the RGB frame
    /// (all of them, or an even sample: `RgbView::floor_sample`), `cloud`
    /// the ToF cloud the marks are read from.
    pub fn floor_plane(
        &mut self,
        pair: &FramePair,
        cloud: &crate::frame::TofCloud,
        in_rgb: &[Point3<f64>],
    ) -> Result<cloud::FloorFit, FloorPlaneError> {
        match &self.floor {
            FloorSource::Fixed(p) => Ok(cloud::FloorFit {
                plane: *p,
                rms_m: crate::plane::rms_within(p, in_rgb, FLOOR_BAND_M),
                inliers: in_rgb.len(),
            }),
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
                let fit = crate::plane::fit_lsq(&pts).map_err(|source| FloorPlaneError::Marks {
                    with_depth,
                    marks_px: px.len(),
                    marks_m: m.len(),
                    source,
                })?;
                // The marks' own fit says how flat the marks are, not how
                // noisy the floor's points are, which the height threshold
                // needs.
                Ok(cloud::FloorFit {
                    rms_m: crate::plane::rms_within(&fit.plane, in_rgb, FLOOR_BAND_M),
                    ..fit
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
                let fit = fit?;
                self.prior = Some(fit.plane);
                Ok(fit)
            }
        }
    }

    /// The patches of `tof` with no return, large as a rock, with floor
    /// around them, mostly off and away from every listed region
    /// (`labels`) and outside `no_depth_ignore_px`: what is there is in no
    /// region. A patch on or beside a region is the unseen part of a rock
    /// that is listed (a flank grazing to the ToF camera, the dark side of
    /// a rock with lit facets). The rays are fitted to this cloud when they
    /// are not known yet.
    fn no_depth(
        &mut self,
        tof: &crate::frame::TofCloud,
        floor: &cloud::FloorFit,
        labels: &crate::classify::RockLabels,
    ) -> Vec<NoDepthResult> {
        if self.params.no_depth_min_area_m2 <= 0.0 {
            return Vec::new();
        }
        let size = (tof.width, tof.height);
        if self.rays.as_ref().is_none_or(|r| r.size != size) {
            self.rays = fit_rays(tof).ok();
        }
        let Some(rays) = &self.rays else {
            return Vec::new();
        };
        let params = NoDepthParams {
            min_area_m2: self.params.no_depth_min_area_m2,
            ..Default::default()
        };
        let size = (labels.width, labels.height);
        let beside = |x: u32, y: u32| {
            let r = NO_DEPTH_BESIDE_PX;
            let (x0, y0) = (x.saturating_sub(r), y.saturating_sub(r));
            let (x1, y1) = ((x + r).min(size.0 - 1), (y + r).min(size.1 - 1));
            // Every `block`-th pixel holds the labels' whole resolution.
            let b = labels.block as usize;
            (y0..=y1)
                .step_by(b)
                .any(|yy| (x0..=x1).step_by(b).any(|xx| labels.at(xx, yy) != 0))
        };
        let ignored = |x: u32, y: u32| {
            let boxes = &self.params.no_depth_ignore_px;
            boxes
                .iter()
                .any(|b| x >= b[0] && y >= b[1] && x < b[2] && y < b[3])
        };
        let share = |p: &NoDepthPatch, on: &dyn Fn(u32, u32) -> bool| {
            let n = p.rgb_px.iter().filter(|&&[x, y]| on(x, y)).count();
            n as f64 / p.rgb_px.len().max(1) as f64
        };
        no_depth_patches(tof, rays, &floor.plane, &self.calibration, size, &params)
            .into_iter()
            .filter(|p| {
                share(p, &ignored) < NO_DEPTH_IGNORED && share(p, &beside) < NO_DEPTH_ON_REGION
            })
            .map(|p| NoDepthResult {
                area_px: p.area_px,
                bbox_px: p.bbox_px,
                centroid_px: p.centroid_px,
                centroid_m: p.centroid_m.coords.into(),
                size_m: p.size_m,
                area_m2: p.area_m2,
            })
            .collect()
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
                    warnings.push(crate::errors::chain(&e));
                    None
                }
            }
        };
        let (regions, labels) = match &floor {
            Some(f) if !projected.points.is_empty() => {
                let params = self.params.on_floor(f.rms_m);
                let c = classify(seg, &projected, &f.plane, &params);
                (c.regions, c.labels)
            }
            _ => (Vec::new(), crate::classify::RockLabels::empty(w, h)),
        };
        let no_depth = match &floor {
            Some(f) => self.no_depth(&tof, f, &labels),
            None => Vec::new(),
        };
        for p in &no_depth {
            warnings.push(format!(
                "no ToF return over {:.2} x {:.2} m of floor around RGB pixel ({:.0}, {:.0}): \
                 a dark or wet rock there has no height and is in no region",
                p.size_m[0], p.size_m[1], p.centroid_px[0], p.centroid_px[1]
            ));
        }
        for wmsg in &warnings {
            tracing::warn!("frame {}: {wmsg}", pair.index);
        }
        Processed {
            result: FrameResult {
                schema: SCHEMA.into(),
                build: crate::build_info::BUILD.into(),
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
                no_depth,
            },
            width: w,
            height: h,
            labels,
            arrived: pair.arrived,
            pair: None,
            json: Default::default(),
        }
    }
}

/// What a reload may change in the stages, read once per frame.
#[derive(Clone, Debug)]
pub struct Tuning {
    /// Bumped by every reload; the analysis stage retunes when it moves.
    pub generation: u64,
    pub segmenter: Segmenter,
    pub analysis: Arc<AnalysisTuning>,
}

/// The analysis stage's reloadable settings.
#[derive(Clone, Debug)]
pub struct AnalysisTuning {
    pub calibration: Calibration,
    pub floor: FloorSource,
    pub params: ClassifyParams,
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
    /// Results whose latency was measured (= published).
    pub latency_count: u64,
    pub latency_mean_ms: Option<f64>,
    pub latency_p50_ms: Option<f64>,
    pub latency_p99_ms: Option<f64>,
    /// The segmentation and the analysis stage's own work on a pair, 50th
    /// percentile: where the latency goes.
    pub segmentation_p50_ms: Option<f64>,
    pub analysis_p50_ms: Option<f64>,
    pub elapsed: Duration,
    /// Each sink's figures at the end.
    pub sinks: Vec<SinkFigures>,
    /// The live cameras' counters, when the source is the cameras.
    pub cameras: Option<String>,
}

/// One sink at the end of a run.
#[derive(Clone, Debug, Default)]
pub struct SinkFigures {
    pub name: String,
    pub delivered: u64,
    /// Dropped from its queue because it fell behind.
    pub dropped: u64,
    pub errors: u64,
    /// Arrival to delivery by this sink, 99th percentile.
    pub latency_p99_ms: Option<f64>,
    /// All of it, and the sink's own counters, for people.
    pub report: String,
}

impl Summary {
    /// The figures of `t` now.
    pub fn of(t: &Telemetry, elapsed: Duration) -> Summary {
        let c = &t.counters;
        let l = |a: &std::sync::atomic::AtomicU64| a.load(Ordering::Relaxed);
        let h = &t.latency.total;
        Summary {
            captured: l(&c.captured),
            skipped: l(&c.skipped),
            camera_losses: l(&c.camera_losses),
            dropped: l(&c.dropped),
            failed: l(&c.failed),
            published: l(&c.published),
            publish_errors: l(&c.publish_errors),
            latency_count: h.count(),
            latency_mean_ms: h.mean_ms(),
            latency_p50_ms: h.percentile_ms(50.0),
            latency_p99_ms: h.percentile_ms(99.0),
            segmentation_p50_ms: t.latency.segmentation.percentile_ms(50.0),
            analysis_p50_ms: t.latency.analysis.percentile_ms(50.0),
            elapsed,
            sinks: t
                .sinks()
                .iter()
                .map(|s| SinkFigures {
                    name: s.name.clone(),
                    delivered: l(&s.delivered),
                    dropped: l(&s.dropped),
                    errors: l(&s.errors),
                    latency_p99_ms: s.latency.percentile_ms(99.0),
                    report: s.report(),
                })
                .collect(),
            cameras: t.cameras().map(|c| c.report()),
        }
    }

    pub fn fps(&self) -> f64 {
        self.published as f64 / self.elapsed.as_secs_f64().max(1e-9)
    }

    pub fn report(&self) -> String {
        let ms = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.1} ms"));
        format!(
            "frames {} published, {} skipped (unreadable), {} dropped (pipeline busy), {} failed; latency mean {}, p50 {}, p99 {} (segmentation p50 {}, analysis p50 {}); {:.2} frames/s over {:.1} s{}",
            self.published,
            self.skipped,
            self.dropped,
            self.failed,
            ms(self.latency_mean_ms),
            ms(self.latency_p50_ms),
            ms(self.latency_p99_ms),
            ms(self.segmentation_p50_ms),
            ms(self.analysis_p50_ms),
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
                hr_per_noise: c.segment.hr_per_noise,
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

/// Runs the whole pipeline until the source ends or `stop` is set, with
/// `sinks` each on its own queue (waiting for them when the source is not
/// live, so a replay at full speed loses nothing), and no reload.
pub fn run(
    source: Box<dyn Source>,
    analyser: impl Analysis,
    sinks: Vec<Box<dyn Sink>>,
    opts: &PipelineOptions,
    stop: Arc<AtomicBool>,
    on_published: OnPublished,
) -> Summary {
    let overflow = if source.is_live() {
        Overflow::DropOldest
    } else {
        Overflow::Wait
    };
    let mut publishers = Publishers::new();
    for (i, sink) in sinks.into_iter().enumerate() {
        publishers.add(&format!("sink-{i}"), sink, overflow);
    }
    let telemetry = Arc::new(Telemetry::default());
    telemetry.set_sinks(publishers.stats());
    let tuning = Arc::new(ArcSwap::from_pointee(Tuning {
        generation: 0,
        segmenter: opts.segmenter,
        analysis: Arc::new(analyser.tuning()),
    }));
    let publishers = Arc::new(Mutex::new(Some(publishers)));
    let stages = Stages {
        queue_pairs: opts.queue_pairs,
        segment_threads: opts.segment_threads,
        tuning,
        telemetry,
        publishers,
    };
    run_stages(source, analyser, &stages, stop, on_published)
}

/// What the stages share with whoever runs them (the daemon swaps `tuning`
/// and the publishers on reload, and reads `telemetry` while they run).
pub struct Stages {
    pub queue_pairs: usize,
    pub segment_threads: usize,
    pub tuning: Arc<ArcSwap<Tuning>>,
    pub telemetry: Arc<Telemetry>,
    /// Taken and finished (every sink flushed) when the pipeline ends.
    pub publishers: Arc<Mutex<Option<Publishers>>>,
}

/// Segments each pair on the rayon pool; a pair whose segmentation fails
/// or panics is counted and skipped.
fn segmentation_stage(
    rx: Receiver<FramePair>,
    tx: Sender<(FramePair, Segmentation)>,
    pool: &rayon::ThreadPool,
    tuning: &ArcSwap<Tuning>,
    t: &Telemetry,
) {
    for pair in rx {
        let segmenter = tuning.load().segmenter;
        t.progress.begin(Stage::Segmentation);
        let began = Instant::now();
        let outcome = std::panic::catch_unwind(AssertUnwindSafe(|| {
            pool.install(|| segmenter.run(&pair.rgb.image))
        }));
        t.progress.end(Stage::Segmentation);
        match outcome {
            Ok(Ok(seg)) => {
                t.latency.segmentation.record(began.elapsed());
                if tx.send((pair, seg)).is_err() {
                    break;
                }
            }
            Ok(Err(e)) => {
                t.counters.failed.fetch_add(1, Ordering::Relaxed);
                tracing::error!("frame {}: cannot segment: {e}; frame skipped", pair.index);
            }
            Err(_) => {
                t.counters.failed.fetch_add(1, Ordering::Relaxed);
                tracing::error!("frame {}: segmentation failed; frame skipped", pair.index);
            }
        }
    }
}

/// Projects, fits the floor and classifies each segmented pair, taking a
/// new tuning between pairs; a pair whose analysis panics is counted and
/// skipped.
fn analysis_stage(
    rx: Receiver<(FramePair, Segmentation)>,
    tx: Sender<Processed>,
    mut analyser: impl Analysis,
    tuning: &ArcSwap<Tuning>,
    t: &Telemetry,
) {
    let mut generation = tuning.load().generation;
    for (pair, seg) in rx {
        let now = tuning.load();
        if now.generation != generation {
            analyser.retune(&now.analysis);
            generation = now.generation;
        }
        t.progress.begin(Stage::Analysis);
        let began = Instant::now();
        let outcome = std::panic::catch_unwind(AssertUnwindSafe(|| analyser.process(&pair, &seg)));
        t.progress.end(Stage::Analysis);
        match outcome {
            Ok(mut out) => {
                t.latency.analysis.record(began.elapsed());
                out.pair = Some(Arc::new(pair));
                if tx.send(out).is_err() {
                    break;
                }
            }
            Err(_) => {
                t.counters.failed.fetch_add(1, Ordering::Relaxed);
                tracing::error!("frame {}: analysis failed; frame skipped", pair.index);
            }
        }
    }
}

/// Stamps each result's latency, then hands it to every sink's queue.
fn publish_stage(rx: Receiver<Processed>, stages: &Stages, on_published: &mut OnPublished) {
    let telemetry = &stages.telemetry;
    for mut out in rx {
        telemetry.progress.begin(Stage::Publisher);
        let latency = out.arrived.elapsed();
        out.result.latency_ms = (latency.as_secs_f64() * 10_000.0).round() / 10.0;
        telemetry.latency.total.record(latency);
        let out = Arc::new(out);
        telemetry.published_now(out.clone());
        if let Some(p) = stages
            .publishers
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .as_ref()
        {
            p.publish(&out);
        }
        telemetry.progress.end(Stage::Publisher);
        on_published(&out);
    }
}

/// Runs the stages until the source ends or `stop`; then finishes every sink.
pub fn run_stages(
    source: Box<dyn Source>,
    analyser: impl Analysis,
    stages: &Stages,
    stop: Arc<AtomicBool>,
    mut on_published: OnPublished,
) -> Summary {
    let started = Instant::now();
    let telemetry = stages.telemetry.clone();
    let (cap_tx, cap_rx) = bounded::<FramePair>(stages.queue_pairs.max(1));
    let (seg_tx, seg_rx) = bounded::<(FramePair, Segmentation)>(STAGE_QUEUE);
    let (out_tx, out_rx) = bounded::<Processed>(STAGE_QUEUE);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(stages.segment_threads)
        .thread_name(|i| format!("segment-{i}"))
        .build()
        .expect("segmentation thread pool");

    std::thread::scope(|s| {
        let drain = cap_rx.clone();
        let (t, st) = (telemetry.clone(), Stop::from_flag(stop.clone()));
        // Named threads: per-thread CPU in `top -H` and in the benches.
        let stage = |name: &str| std::thread::Builder::new().name(name.into());
        stage("capture")
            .spawn_scoped(s, move || capture_stage(source, cap_tx, drain, &t, &st))
            .expect("spawn the capture thread");

        let (t, tuning) = (telemetry.clone(), stages.tuning.clone());
        let pool = &pool;
        stage("segmentation")
            .spawn_scoped(s, move || {
                segmentation_stage(cap_rx, seg_tx, pool, &tuning, &t)
            })
            .expect("spawn a pipeline thread");
        let (t, tuning) = (telemetry.clone(), stages.tuning.clone());
        stage("analysis")
            .spawn_scoped(s, move || {
                analysis_stage(seg_rx, out_tx, analyser, &tuning, &t)
            })
            .expect("spawn a pipeline thread");
        // The publisher runs on this thread.
        publish_stage(out_rx, stages, &mut on_published);
    });
    let publishers = stages
        .publishers
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .take();
    let stats = publishers.as_ref().map(|p| p.stats()).unwrap_or_default();
    if let Some(p) = publishers {
        p.finish();
    }
    let summary = Summary::of(&telemetry, started.elapsed());
    telemetry.retire_sinks(&stats);
    Summary {
        publish_errors: telemetry.publish_errors(),
        ..summary
    }
}

#[cfg(test)]
mod tests {
    use super::{fetch_wait, InFlight, Typical, POLL_FREE};
    use std::time::Duration;

    const MS: Duration = Duration::from_millis(1);

    fn typical(s: u32, a: u32, f: u32) -> Typical {
        Typical {
            segmentation: Some(s * MS),
            analysis: Some(a * MS),
            fetch: Some(f * MS),
        }
    }

    fn at(segmenting: u32, analysing: u32) -> InFlight {
        InFlight {
            segmenting: segmenting * MS,
            analysing: analysing * MS,
        }
    }

    #[test]
    fn the_newest_pair_is_fetched_just_before_the_pair_in_flight_leaves_analysis() {
        // Segmentation 70 ms, analysis 40, a fetch 30. 20 ms into
        // segmenting a pair, 90 ms remain before it is analysed: fetch the
        // next 60 ms later, so that it is ready as the pipeline frees.
        assert_eq!(fetch_wait(at(20, 0), typical(70, 40, 30)), 60 * MS);
        // Segmented, 5 ms into its analysis: 35 ms remain.
        assert_eq!(fetch_wait(at(0, 5), typical(70, 40, 30)), 5 * MS);
        // The next pair already segmenting while this one is analysed
        // waits for that one only.
        assert_eq!(fetch_wait(at(60, 30), typical(70, 40, 30)), 20 * MS);
        // Late already, or a fetch slower than what remains: at once.
        assert_eq!(fetch_wait(at(0, 45), typical(70, 40, 30)), Duration::ZERO);
        assert_eq!(fetch_wait(at(0, 5), typical(70, 40, 50)), Duration::ZERO);
        // Nothing in flight: at once.
        assert_eq!(fetch_wait(at(0, 0), typical(70, 40, 30)), Duration::ZERO);
    }

    #[test]
    fn without_typical_times_the_pair_waits_until_nothing_is_in_flight() {
        for unknown in [
            Typical {
                segmentation: None,
                ..typical(70, 40, 30)
            },
            Typical {
                analysis: None,
                ..typical(70, 40, 30)
            },
            Typical {
                fetch: None,
                ..typical(70, 40, 30)
            },
        ] {
            assert_eq!(fetch_wait(at(20, 0), unknown), POLL_FREE);
            assert_eq!(fetch_wait(at(0, 20), unknown), POLL_FREE);
            assert_eq!(fetch_wait(at(0, 0), unknown), Duration::ZERO);
        }
    }
}
