//! Command-line interface: argument types and dispatch.

mod calibrate;
mod cameras;
mod evaluate;
mod fake_camera;
mod fit_floor;
pub mod logging;
mod progress;
mod replay;
mod segment;
mod signals;
mod simulate;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use oresight::config::{Config, FloorMode};
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(
    name = "oresight",
    version = oresight::build_info::VERSION,
    about = "Sees ore above a winze: RGB + ToF segmentation, classification and 3D measurement for a rock breaker"
)]
pub struct Cli {
    /// More log detail (-v debug, -vv trace); ORESIGHT_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run the daemon: frames from the configured source, results to the configured publishers.
    Run(RunArgs),
    /// Process a recording through the full pipeline and write results and label images.
    Replay(replay::ReplayArgs),
    /// Validate a configuration file and print the effective configuration.
    CheckConfig {
        /// The configuration file to check.
        file: PathBuf,
    },
    /// Write synthetic recordings with ground truth.
    #[command(subcommand)]
    Simulate(simulate::SimulateCommand),
    /// Score a replay run against a recording's truth, or a calibration against the true rig.
    Evaluate(evaluate::EvaluateArgs),
    /// Calibrate the RGB intrinsics and the ToF-to-RGB transform from views of a circle-grid board.
    Calibrate(calibrate::CalibrateArgs),
    /// Fit the winze floor plane from a recording of the empty winze or of floor marks.
    FitFloor(fit_floor::FitFloorArgs),
    /// Record frame pairs from the live cameras into a recording that replay reads back.
    Record(cameras::RecordArgs),
    /// List the GenICam cameras found, or the key features of one.
    Cameras(cameras::CamerasArgs),
    /// Segment one image with mean-shift: labels and an overlay of region boundaries.
    Segment(segment::SegmentArgs),
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum FloorArg {
    Auto,
    Fixed,
    Points,
}

impl From<FloorArg> for FloorMode {
    fn from(f: FloorArg) -> Self {
        match f {
            FloorArg::Auto => FloorMode::Auto,
            FloorArg::Fixed => FloorMode::Fixed,
            FloorArg::Points => FloorMode::Points,
        }
    }
}

/// Options shared by `run` and `replay`.
#[derive(Args, Debug, Clone)]
pub struct CommonArgs {
    /// Configuration file [default: $ORESIGHT_CONFIG, ./config/oresight.toml, /etc/oresight/oresight.toml].
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Calibration file (K, dist, R, t_mm); overrides the config's `calibration`.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// How the floor plane is found; overrides the config's `floor.mode`.
    #[arg(long, value_enum)]
    pub floor: Option<FloorArg>,
    /// The pipeline's segmenter; overrides the config's `segment.method`.
    #[arg(long, value_enum)]
    pub segmenter: Option<SegmenterArg>,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SegmenterArg {
    WholeFrame,
    MeanShift,
}

#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    #[command(flatten)]
    pub cameras: cameras::CameraOverrides,
    /// Run the daemon, every publisher included, on this recording instead of the configured source.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["rgb_camera", "tof_camera"])]
    pub replay: Option<PathBuf>,
    /// With --replay: start the recording again at its end, forever.
    #[arg(long = "loop", requires = "replay")]
    pub loop_forever: bool,
    /// With --replay: pace frames by their timestamps, as live cameras would.
    #[arg(long, requires = "replay")]
    pub realtime: bool,
}

/// The config the tools (`segment`, `evaluate`) read when it exists.
pub fn default_config_path() -> PathBuf {
    config_candidates()
        .into_iter()
        .find(|p| p.exists())
        .unwrap_or_else(|| PathBuf::from("/etc/oresight/oresight.toml"))
}

/// Where the config is looked for when `--config` is not given.
fn config_candidates() -> Vec<PathBuf> {
    if let Some(p) = std::env::var_os("ORESIGHT_CONFIG") {
        return vec![PathBuf::from(p)];
    }
    vec![
        PathBuf::from("config/oresight.toml"),
        PathBuf::from("/etc/oresight/oresight.toml"),
    ]
}

/// The config file `--config` names, or the first that exists of
/// $ORESIGHT_CONFIG, ./config/oresight.toml, /etc/oresight/oresight.toml;
/// `None` when there is none (the built-in defaults apply).
pub fn config_path(common: &CommonArgs) -> Option<PathBuf> {
    if let Some(p) = &common.config {
        return Some(p.clone());
    }
    let candidates = config_candidates();
    if std::env::var_os("ORESIGHT_CONFIG").is_some() {
        // Named on purpose: missing is an error, not a fallback.
        return candidates.into_iter().next();
    }
    candidates.into_iter().find(|p| p.exists())
}

/// Loads the config (or, with no file anywhere, the built-in defaults,
/// said once in the log) and applies the command-line overrides.
pub fn load_config(common: &CommonArgs) -> Result<Config> {
    let (mut cfg, path) = match config_path(common) {
        Some(path) => (Config::load(&path)?, path),
        None => {
            let cfg = Config::builtin()?;
            tracing::info!(
                "no configuration file (looked for {}): running on the built-in defaults, calibration {}",
                config_candidates()
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
                cfg.calibration.display()
            );
            (cfg, PathBuf::from("(built-in defaults)"))
        }
    };
    for w in cfg.warnings(&path) {
        tracing::warn!("{w}");
    }
    if let Some(c) = &common.calibration {
        cfg.calibration = c.clone();
    }
    if let Some(m) = common.segmenter {
        cfg.segment.method = match m {
            SegmenterArg::WholeFrame => oresight::config::SegmentMethod::WholeFrame,
            SegmenterArg::MeanShift => oresight::config::SegmentMethod::MeanShift,
        };
    }
    if let Some(f) = common.floor {
        cfg.floor.mode = f.into();
        cfg.validate(&path).context("after applying --floor")?;
    }
    Ok(cfg)
}

pub fn dispatch(cli: Cli) -> Result<()> {
    if !matches!(cli.command, Command::Run(_)) {
        signals::quiet_on_closed_pipe();
    }
    match cli.command {
        Command::Run(args) => replay::run_daemon(&args),
        Command::Replay(args) => replay::replay(&args),
        Command::CheckConfig { file } => check_config(&file),
        Command::Simulate(cmd) => simulate::simulate(cmd),
        Command::Evaluate(args) => evaluate::evaluate(&args),
        Command::Calibrate(args) => calibrate::calibrate(&args),
        Command::FitFloor(args) => fit_floor::fit_floor(&args),
        Command::Record(args) => cameras::record(&args),
        Command::Cameras(args) => cameras::cameras(&args),
        Command::Segment(args) => segment::segment(&args),
    }
}

fn check_config(file: &Path) -> Result<()> {
    let cfg = Config::load(file)?;
    let cal = oresight::calib::load_calibration(&cfg.calibration)?;
    for w in cfg.warnings(file) {
        tracing::warn!("{w}");
    }
    // The effective config goes to a terminal or a ticket: not the password.
    let mut shown = cfg.clone();
    if let Some(m) = shown.publish.mqtt.as_mut() {
        if m.password.is_some() {
            m.password = Some("(hidden)".into());
        }
    }
    print!("{}", shown.to_toml());
    eprintln!(
        "{}: valid; calibration {} loads (fx {:.1}, fy {:.1}, |t| {:.1} mm)",
        file.display(),
        cfg.calibration.display(),
        cal.rgb.k[(0, 0)],
        cal.rgb.k[(1, 1)],
        cal.tof_to_rgb.translation.vector.norm() * 1000.0
    );
    Ok(())
}
