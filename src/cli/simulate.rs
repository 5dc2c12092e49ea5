//! `oresight simulate`: writes synthetic recordings with truth.

use anyhow::{bail, Result};
use clap::{Args, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use oresight::record::RecordingWriter;
use oresight::recording::{FrameEntry, RgbPixelFormat};
use oresight::sim::{self, Rig, SceneParams};
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(Subcommand, Debug)]
pub enum SimulateCommand {
    /// A winze scene: floor, ore and piles, seen by both cameras.
    Scene(SceneArgs),
    /// A calibration board recording (not built yet).
    Calibration(super::Passthrough),
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Light {
    Harsh,
    Even,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum PixelFormat {
    #[value(name = "RGB8")]
    Rgb8,
    #[value(name = "BayerRG8")]
    BayerRg8,
}

#[derive(Args, Debug)]
pub struct SceneArgs {
    /// Output recording directory (created).
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value_t = 3)]
    pub frames: u64,
    /// Seed of the scenes and the noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Seed of the camera rig: recordings with the same rig seed share one calibration.
    #[arg(long, default_value_t = 1)]
    pub rig_seed: u64,
    /// Ore rocks per frame.
    #[arg(long, default_value_t = 5)]
    pub ore: usize,
    /// Piles of small pieces per frame.
    #[arg(long, default_value_t = 1)]
    pub piles: usize,
    /// Camera height above the floor, metres.
    #[arg(long, default_value_t = 5.0)]
    pub height_m: f64,
    #[arg(long, value_enum, default_value_t = Light::Harsh)]
    pub light: Light,
    /// How the RGB frames are stored.
    #[arg(long, value_enum, default_value_t = PixelFormat::Rgb8)]
    pub pixel_format: PixelFormat,
    /// Frame period, milliseconds.
    #[arg(long, default_value_t = 100)]
    pub period_ms: u64,
}

pub fn simulate(cmd: SimulateCommand) -> Result<()> {
    match cmd {
        SimulateCommand::Scene(a) => scene(&a),
        SimulateCommand::Calibration(_) => bail!("`oresight simulate calibration` is not built yet; it arrives with the cross-calibration work"),
    }
}

fn scene(a: &SceneArgs) -> Result<()> {
    if !(3.0..=8.0).contains(&a.height_m) {
        bail!(
            "--height-m {} is outside the supported 3 to 8 m",
            a.height_m
        );
    }
    if a.frames == 0 {
        bail!("--frames must be at least 1");
    }
    let rig = Rig::from_seed(a.rig_seed, a.height_m);
    let params = SceneParams {
        ore: a.ore,
        piles: a.piles,
        height_m: a.height_m,
        harsh_light: matches!(a.light, Light::Harsh),
    };
    let fmt = match a.pixel_format {
        PixelFormat::Rgb8 => RgbPixelFormat::RGB8,
        PixelFormat::BayerRg8 => RgbPixelFormat::BayerRG8,
    };
    let desc = format!(
        "oresight simulate scene --frames {} --seed {} --rig-seed {} --ore {} --piles {} --height-m {} --light {:?}",
        a.frames, a.seed, a.rig_seed, a.ore, a.piles, a.height_m, a.light
    );
    let mut w = RecordingWriter::create(&a.out, sim::recording_meta(&desc, fmt, a.rig_seed))?;
    w.write_truth_calibration(&rig.calibration)?;
    let bar = if std::io::stderr().is_terminal() {
        ProgressBar::new(a.frames)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "rendering {bar:40} {pos}/{len} frame pairs [{elapsed_precise}]",
        )
        .expect("template"),
    );
    let t0 = 1_765_540_000_000_000_000u64;
    for i in 0..a.frames {
        let start = std::time::Instant::now();
        let f = sim::simulate_scene_frame(&rig, &params, a.seed, i);
        let rgb_ts = t0 + i * a.period_ms * 1_000_000;
        w.write_pair(
            FrameEntry {
                index: i,
                rgb_ts_ns: rgb_ts,
                tof_ts_ns: rgb_ts + 4_000_000,
            },
            &f.pair.rgb,
            &f.pair.tof,
        )?;
        w.write_truth(i, &f.pair.truth, &f.truth)?;
        tracing::info!(
            "frame {i}: {} instances, rendered in {:.1} s",
            f.truth.instances.len(),
            start.elapsed().as_secs_f64()
        );
        bar.inc(1);
    }
    bar.finish_and_clear();
    let layout = w.finish()?;
    eprintln!(
        "wrote {} frame pairs to {}",
        a.frames,
        layout.root.display()
    );
    Ok(())
}
