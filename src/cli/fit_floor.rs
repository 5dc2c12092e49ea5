//! `oresight fit-floor`: the winze floor plane from a recording of the empty
//! winze (`--floor auto`, the default) or of the marked floor points
//! (`--floor points`, the config's `floor.marks_px` / `floor.marks_m`),
//! written as a `[floor]` section with `mode = "fixed"` for the config.

use super::{load_config, CommonArgs};
use anyhow::{bail, Context, Result};
use clap::Args;
use nalgebra::Point3;
use oresight::config::{FloorConfig, FloorMode};
use oresight::pipeline::FloorSource;
use oresight::plane::{fit_floor_frames, pool_fits, FloorFit};
use oresight::source::replay::ReplaySource;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct FitFloorArgs {
    /// A recording of the empty winze (or of the floor marks).
    pub recording: PathBuf,
    /// Where to write the `[floor]` section.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub common: CommonArgs,
}

pub fn fit_floor(a: &FitFloorArgs) -> Result<()> {
    let cfg = load_config(&a.common)?;
    let mut analyser = super::replay::analyser(&cfg)?;
    let calibration = analyser.calibration;
    let src = ReplaySource::open(&a.recording, false, false)?;
    let entries = src.entries().to_vec();
    let bar = super::progress::bar(Some(entries.len() as u64), "fitting", "frames");
    let mut clouds: Vec<Vec<Point3<f64>>> = Vec::new();
    let mut per_mark_fits: Vec<FloorFit> = Vec::new();
    for e in &entries {
        bar.inc(1);
        let pair = match src.read(e) {
            Ok(p) => p,
            Err(err) => {
                eprintln!("frame {}: skipped: {err}", e.index);
                continue;
            }
        };
        // The same cloud the daemon fits its floor to: specks dropped.
        let mut cloud = pair.tof.decode();
        oresight::cloud::speckle::drop_isolated(&mut cloud);
        let in_rgb = calibration.points_to_rgb(&cloud);
        match cfg.floor.mode {
            FloorMode::Auto => clouds.push(in_rgb),
            FloorMode::Points => match analyser.floor_plane(&pair, &cloud, &in_rgb) {
                Ok(f) => per_mark_fits.push(f),
                Err(err) => eprintln!(
                    "frame {}: skipped: {}",
                    e.index,
                    oresight::errors::chain(&err)
                ),
            },
            FloorMode::Fixed => bail!(
                "fit-floor fits the plane: use --floor auto (an empty winze) or --floor points (the config's marks), not the fixed plane of the config"
            ),
        }
    }
    bar.finish_and_clear();
    let (fit, spread, frames) = match cfg.floor.mode {
        FloorMode::Points => {
            if per_mark_fits.is_empty() {
                bail!(
                    "{}: no frame gave a plane through the marks",
                    a.recording.display()
                );
            }
            let (fit, spread) = pool_fits(&per_mark_fits)?;
            (fit, spread, per_mark_fits.len())
        }
        _ => {
            let params = match FloorSource::from_config(&cfg.floor) {
                FloorSource::Auto(p) => p,
                _ => unreachable!("auto mode"),
            };
            let (fit, spread) = fit_floor_frames(&clouds, &params)
                .with_context(|| format!("{}: no floor plane found", a.recording.display()))?;
            (fit, spread, clouds.len())
        }
    };
    let n = fit.plane.normal;
    let text = format!(
        "# oresight fit-floor {} ({:?} mode): {frames} frames, RMS residual {:.1} mm,\n\
         # largest angle between one frame's plane and this one {:.3} deg.\n\
         # Paste into oresight.toml in place of its [floor] section.\n{}",
        a.recording.display(),
        cfg.floor.mode,
        fit.rms_m * 1000.0,
        spread.to_degrees(),
        FloorConfig::fixed_section([n.x, n.y, n.z], fit.plane.d)?,
    );
    write(&a.out, &text)?;
    println!(
        "floor: normal [{:.5}, {:.5}, {:.5}], d {:.4} m, RMS {:.1} mm over {} inliers, {frames} frames, spread {:.3} deg",
        n.x,
        n.y,
        n.z,
        fit.plane.d,
        fit.rms_m * 1000.0,
        fit.inliers,
        spread.to_degrees()
    );
    eprintln!("wrote {}", a.out.display());
    Ok(())
}

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("--out {}: cannot write", path.display()))
}
