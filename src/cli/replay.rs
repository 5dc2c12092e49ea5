//! `oresight replay` and `oresight run`: build the source, the analyser and
//! the sinks from the config and the flags, run the pipeline, summarise.

use super::CommonArgs;
use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::ProgressBar;
use oresight::config::{Config, SourceKind};
use oresight::daemon;
use oresight::pipeline::{self, Analyser, PipelineOptions};
use oresight::publish::{JsonLines, LabelDir, OverlayDir, Sink};
use oresight::source::{ReplaySource, Source};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// Recording directory (recording.toml, frames.csv, rgb/, tof/).
    pub recording: PathBuf,
    /// Write one result object per frame pair here (JSON Lines); default: standard output.
    #[arg(long)]
    pub results_out: Option<PathBuf>,
    /// Write one 16-bit label PNG per frame pair into this directory.
    #[arg(long)]
    pub labels_out: Option<PathBuf>,
    /// Write a half-size picture of every frame with its regions and crack points here.
    #[arg(long)]
    pub overlay_out: Option<PathBuf>,
    /// Pace frames by their timestamps (and drop when the pipeline is busy, as live cameras do).
    #[arg(long)]
    pub realtime: bool,
    /// Start again at the end of the recording, forever.
    #[arg(long = "loop")]
    pub loop_forever: bool,
    #[command(flatten)]
    pub common: CommonArgs,
}

pub(super) fn analyser(cfg: &Config) -> Result<Analyser> {
    Ok(daemon::analyser(&daemon::analysis_tuning(cfg)?))
}

/// A recording that carries its rig's calibration (`truth/calibration.toml`)
/// replayed with a different one gives misplaced rocks without any error:
/// say so, with the figure and the fix.
fn warn_if_other_rig(analyser: &Analyser, source: &ReplaySource, cfg: &Config) {
    let path = source.layout().truth_calibration();
    let Ok(own) = oresight::calib::load_calibration(&path) else {
        return;
    };
    let m = source.meta();
    let score = oresight::evaluate::score_calibration(
        &own,
        &analyser.calibration,
        (m.rgb.camera.width, m.rgb.camera.height),
    );
    let worst = score
        .misalignment_rms_px
        .iter()
        .map(|&(_, px)| px)
        .fold(0.0, f64::max);
    if worst > OTHER_RIG_PX {
        tracing::warn!(
            "recording's {} differs from the calibration in use ({}): ToF points land {worst:.1} px apart (rotation {:.2} deg, translation {:.1} mm); if the recording is from another rig, pass its calibration with --calibration",
            path.display(),
            cfg.calibration.display(),
            score.rotation_err_deg,
            score.translation_err_mm
        );
    }
}

/// Misalignment (RMS px at 3-6 m) above which two calibrations are of
/// different rigs rather than two estimates of one.
const OTHER_RIG_PX: f64 = 5.0;

fn execute(
    source: Box<dyn Source>,
    cfg: &Config,
    sinks: Vec<Box<dyn Sink>>,
    what: &str,
) -> Result<()> {
    let analyser = analyser(cfg)?;
    daemon::check_geometry(&analyser.calibration, source.as_ref(), cfg, what)?;
    let bar = progress_bar(source.expected_frames());
    let progress = bar.clone();
    let opts = PipelineOptions {
        queue_pairs: cfg.pipeline.queue_pairs,
        segment_threads: cfg.pipeline.segment_threads,
        segmenter: pipeline::Segmenter::from_config(cfg),
    };
    let summary = pipeline::run(
        source,
        analyser,
        sinks,
        &opts,
        super::signals::stop_flag(None),
        Box::new(move |p| {
            progress.inc(1);
            progress.set_message(format!("{} regions", p.result.regions.len()));
        }),
    );
    bar.finish_and_clear();
    conclude(&summary)
}

/// A progress bar on a terminal, nothing otherwise (logs stay clean).
fn progress_bar(expected: Option<u64>) -> ProgressBar {
    super::progress::bar(expected, "replaying", "frames")
}

/// Prints the summary; an error when results were lost or nothing could be read.
fn conclude(summary: &pipeline::Summary) -> Result<()> {
    eprintln!("{}", summary.report());
    for s in &summary.sinks {
        eprintln!("  {}", s.report);
    }
    if let Some(c) = &summary.cameras {
        eprintln!("{c}");
    }
    if summary.publish_errors > 0 {
        bail!(
            "{} result(s) could not be written (see the errors above); what was written is whole",
            summary.publish_errors
        );
    }
    if summary.published == 0 && summary.skipped > 0 {
        bail!(
            "no frame could be processed: all {} were unreadable (see the warnings above)",
            summary.skipped
        );
    }
    Ok(())
}

pub fn replay(args: &ReplayArgs) -> Result<()> {
    let mut cfg = super::load_config(&args.common)?;
    cfg.source.realtime = args.realtime;
    cfg.source.loop_forever = args.loop_forever;
    let source = ReplaySource::open(&args.recording, args.realtime, args.loop_forever)
        .with_context(|| format!("cannot replay {}", args.recording.display()))?;
    let mut sinks: Vec<Box<dyn Sink>> = Vec::new();
    match &args.results_out {
        Some(p) => sinks.push(Box::new(JsonLines::create(p)?)),
        None => sinks.push(Box::new(JsonLines::stdout())),
    }
    if let Some(d) = &args.labels_out {
        sinks.push(Box::new(LabelDir::create(d)?));
    }
    if let Some(d) = &args.overlay_out {
        let cal = oresight::calib::load_calibration(&cfg.calibration)?;
        sinks.push(Box::new(OverlayDir::create(d, cal.rgb)?));
    }
    warn_if_other_rig(&analyser(&cfg)?, &source, &cfg);
    let what = format!("recording {}", args.recording.display());
    execute(Box::new(source), &cfg, sinks, &what)
}

/// The configuration `run` uses: the file (or the built-in defaults) and
/// every command-line override, read again the same way on SIGHUP.
fn daemon_config(args: &super::RunArgs) -> Result<Config> {
    let mut cfg = super::load_config(&args.common)?;
    super::cameras::apply_camera_overrides(&mut cfg, &args.cameras)?;
    if let Some(dir) = &args.replay {
        cfg.source.kind = SourceKind::Replay;
        cfg.source.replay = Some(dir.clone());
        cfg.source.realtime = args.realtime;
        cfg.source.loop_forever = args.loop_forever;
    }
    Ok(cfg)
}

pub fn run_daemon(args: &super::RunArgs) -> Result<()> {
    let cfg = daemon_config(args)?;
    let (reload_tx, reloads) = crossbeam_channel::unbounded();
    let again = args.clone();
    let on_hup = move || match daemon_config(&again) {
        Ok(c) => {
            tracing::info!("SIGHUP: configuration read and valid; applying it");
            let _ = reload_tx.send(c);
        }
        Err(e) => tracing::error!(
            "SIGHUP: configuration refused, the running one stays: {}",
            oresight::errors::chain(e.as_ref())
        ),
    };
    let stop = super::signals::stop_flag(Some(Box::new(on_hup)));
    let bar = progress_bar(None);
    let progress = bar.clone();
    let summary = daemon::run(
        cfg,
        daemon::Control { stop, reloads },
        Box::new(move |p| {
            progress.inc(1);
            progress.set_message(format!("{} regions", p.result.regions.len()));
        }),
    )?;
    bar.finish_and_clear();
    conclude(&summary)
}
