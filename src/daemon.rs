//! The daemon as `oresight run` runs it: the source, the analysis and the
//! publishers built from one `Config`; reload applies a new `Config`
//! between frames; systemd hears when it is ready and, while the pipeline
//! moves, that it is alive. The CLI reads files and signals; this module
//! gets finished `Config`s.

use crate::calib::Calibration;
use crate::config::{Config, SourceKind};
use crate::pipeline::{
    self, Analyser, AnalysisTuning, FloorSource, OnPublished, Stages, Summary, Tuning,
};
use crate::publish::build::{self, SinkContext};
use crate::source::camera::SourceStats;
use crate::source::{CameraSource, ReplaySource, Source};
use crate::telemetry::Telemetry;
use anyhow::{bail, Context, Result};
use arc_swap::ArcSwap;
use crossbeam_channel::Receiver;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// What the CLI hands the running daemon.
pub struct Control {
    /// Set by SIGINT/SIGTERM: finish the frame in flight, flush, stop.
    pub stop: Arc<AtomicBool>,
    /// Configurations read and validated after SIGHUP, to apply.
    pub reloads: Receiver<Config>,
}

/// A source, what it is (for messages), and its camera counters.
type Opened = (Box<dyn Source>, String, Option<Arc<SourceStats>>);

/// The source `cfg` names, what it is (for messages), and its camera counters.
pub fn open_source(cfg: &Config) -> Result<Opened> {
    Ok(match cfg.source.kind {
        SourceKind::Replay => {
            let path = cfg
                .source
                .replay
                .clone()
                .context("source.replay is not set")?;
            let s = ReplaySource::open(&path, cfg.source.realtime, cfg.source.loop_forever)
                .with_context(|| format!("source.replay = {}", path.display()))?;
            (Box::new(s), format!("recording {}", path.display()), None)
        }
        SourceKind::Cameras => {
            let s = CameraSource::start(&cfg.source);
            let stats = s.stats();
            let what = format!(
                "cameras {} (RGB) and {} (ToF)",
                cfg.source.rgb.camera, cfg.source.tof.camera
            );
            (Box::new(s), what, Some(stats))
        }
    })
}

/// The analysis settings of `cfg`, its calibration file read.
pub fn analysis_tuning(cfg: &Config) -> Result<AnalysisTuning> {
    Ok(AnalysisTuning {
        calibration: crate::calib::load_calibration(&cfg.calibration)?,
        floor: FloorSource::from_config(&cfg.floor),
        params: cfg.classify.clone(),
    })
}

pub fn analyser(t: &AnalysisTuning) -> Analyser {
    Analyser::new(t.calibration, t.floor.clone(), t.params.clone())
}

/// A calibration made for another image size would misplace every point.
pub fn check_geometry(
    cal: &Calibration,
    source: &dyn Source,
    cfg: &Config,
    what: &str,
) -> Result<()> {
    let m = source.meta();
    if let Some((w, h)) = cal.image_size {
        if (w, h) != (m.rgb.camera.width, m.rgb.camera.height) {
            bail!(
                "calibration {} is for a {w}x{h} RGB image, but {what} has {}x{} (rgb.width/rgb.height); pass the matching --calibration",
                cfg.calibration.display(),
                m.rgb.camera.width,
                m.rgb.camera.height
            );
        }
    }
    Ok(())
}

/// The keys a running daemon cannot change: they need a restart.
fn restart_only(old: &Config, new: &Config) -> Vec<&'static str> {
    let mut keys = Vec::new();
    if old.source != new.source {
        keys.push("[source] (the cameras or the recording)");
    }
    if old.pipeline != new.pipeline {
        keys.push("[pipeline]");
    }
    keys
}

/// The sections of `new` that differ from `old` and apply while running.
fn changed_live(old: &Config, new: &Config) -> Vec<&'static str> {
    let mut keys = Vec::new();
    if old.calibration != new.calibration {
        keys.push("calibration");
    }
    if old.segment != new.segment {
        keys.push("[segment]");
    }
    if old.edges != new.edges {
        keys.push("[edges]");
    }
    if old.floor != new.floor {
        keys.push("[floor]");
    }
    if old.classify != new.classify {
        keys.push("[classify]");
    }
    keys
}

/// Runs the daemon until the source ends or `control.stop`.
pub fn run(cfg: Config, control: Control, on_published: OnPublished) -> Result<Summary> {
    let (source, what, cameras) = open_source(&cfg)?;
    let analysis = analysis_tuning(&cfg)?;
    check_geometry(&analysis.calibration, source.as_ref(), &cfg, &what)?;
    let telemetry = Arc::new(Telemetry::default());
    if let Some(c) = cameras {
        telemetry.set_cameras(c);
    }
    let rt = build::network_runtime().context("cannot start the network publishers' runtime")?;
    let ctx = SinkContext {
        telemetry: telemetry.clone(),
        rt: rt.handle().clone(),
        intrinsics: analysis.calibration.rgb,
        source: what,
        live: source.is_live(),
    };
    let publishers = build::start(&cfg.publish, &ctx)?;
    let stages = Stages {
        queue_pairs: cfg.pipeline.queue_pairs,
        segment_threads: cfg.pipeline.segment_threads,
        tuning: Arc::new(ArcSwap::from_pointee(Tuning {
            generation: 0,
            segmenter: pipeline::Segmenter::from_config(&cfg),
            analysis: Arc::new(analysis.clone()),
        })),
        telemetry: telemetry.clone(),
        publishers: Arc::new(Mutex::new(Some(publishers))),
    };
    let done = AtomicBool::new(false);
    let summary = std::thread::scope(|s| {
        std::thread::Builder::new()
            .name("reload".into())
            .spawn_scoped(s, || {
                reload_loop(cfg, &control.reloads, &stages, &ctx, &done)
            })
            .expect("spawn the reload thread");
        std::thread::Builder::new()
            .name("systemd".into())
            .spawn_scoped(s, || crate::systemd::supervise(&telemetry, &done))
            .expect("spawn the systemd thread");
        let summary = pipeline::run_stages(
            source,
            analyser(&analysis),
            &stages,
            control.stop.clone(),
            on_published,
        );
        crate::systemd::stopping();
        done.store(true, Ordering::Relaxed);
        summary
    });
    // The network tasks have been told to end; do not wait on stragglers.
    rt.shutdown_timeout(Duration::from_secs(1));
    Ok(summary)
}

/// Applies each new configuration from `reloads` until `done`.
fn reload_loop(
    mut current: Config,
    reloads: &Receiver<Config>,
    stages: &Stages,
    ctx: &SinkContext,
    done: &AtomicBool,
) {
    while !done.load(Ordering::Relaxed) {
        let Ok(new) = reloads.recv_timeout(Duration::from_millis(100)) else {
            continue;
        };
        crate::systemd::reloading();
        if let Some(applied) = apply(&current, new, stages, ctx) {
            current = applied;
        }
        crate::systemd::reloaded();
    }
}

/// Applies `new` over `old`: analysis settings from the next frame, changed
/// sinks rebuilt; restart-only keys keep their running values. Returns the
/// configuration now in force, or `None` when `new` was refused.
fn apply(old: &Config, new: Config, stages: &Stages, ctx: &SinkContext) -> Option<Config> {
    let analysis = match analysis_tuning(&new) {
        Ok(a) => a,
        Err(e) => {
            tracing::error!(
                "reload refused, the running configuration stays: {}",
                crate::errors::chain(e.as_ref())
            );
            return None;
        }
    };
    let mut applied = new;
    let restart = restart_only(old, &applied);
    if !restart.is_empty() {
        tracing::warn!(
            "reload: {} changed, which takes a restart (systemctl restart oresight); running on the old values meanwhile",
            restart.join(", ")
        );
        applied.source = old.source.clone();
        applied.pipeline = old.pipeline.clone();
    }
    let live = changed_live(old, &applied);
    if !live.is_empty() {
        let generation = stages.tuning.load().generation + 1;
        stages.tuning.store(Arc::new(Tuning {
            generation,
            segmenter: pipeline::Segmenter::from_config(&applied),
            analysis: Arc::new(analysis),
        }));
    }
    let (sinks, errors) =
        build::reconfigure(&stages.publishers, &old.publish, &applied.publish, ctx);
    for e in &errors {
        tracing::error!(
            "reload: {}; that publisher stays off until the next reload",
            crate::errors::chain(e)
        );
    }
    let mut all: Vec<&str> = live;
    all.extend(sinks);
    tracing::info!(
        "configuration reloaded: {}",
        if all.is_empty() {
            "nothing that applies while running changed".to_string()
        } else {
            format!("{} in force from the next frame", all.join(", "))
        }
    );
    Some(applied)
}
