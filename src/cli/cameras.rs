//! `oresight cameras` (what is on the network, and what one camera says of
//! itself) and `oresight record` (live pairs into a recording).

use anyhow::{bail, Context, Result};
use clap::Args;
use oresight::config::{Config, SourceKind};
use oresight::record::PairRecorder;
use oresight::source::camera::device;
use oresight::source::{CameraSource, Source, SourceError, Stop};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// `--rgb-camera` / `--tof-camera`: override the config's cameras.
#[derive(Args, Debug, Clone, Default)]
pub struct CameraOverrides {
    /// The RGB camera (serial, Aravis device id or IP); overrides source.rgb.camera
    /// and makes the source the cameras.
    #[arg(long)]
    pub rgb_camera: Option<String>,
    /// The ToF camera (serial, Aravis device id or IP); overrides source.tof.camera.
    #[arg(long)]
    pub tof_camera: Option<String>,
}

pub fn apply_camera_overrides(cfg: &mut Config, o: &CameraOverrides) -> Result<()> {
    if o.rgb_camera.is_none() && o.tof_camera.is_none() {
        return Ok(());
    }
    if let Some(c) = &o.rgb_camera {
        cfg.source.rgb.camera = c.clone();
    }
    if let Some(c) = &o.tof_camera {
        cfg.source.tof.camera = c.clone();
    }
    cfg.source.kind = SourceKind::Cameras;
    cfg.validate(std::path::Path::new("(command line)"))
        .context("after applying --rgb-camera/--tof-camera")?;
    Ok(())
}

#[derive(Args, Debug)]
pub struct CamerasArgs {
    /// Print the key features of this camera (serial, Aravis device id or IP).
    #[arg(long, value_name = "ID")]
    pub features: Option<String>,
}

pub fn cameras(a: &CamerasArgs) -> Result<()> {
    if let Some(id) = &a.features {
        let cam = device::open(oresight::config::CameraRole::Rgb, id).map_err(|e| {
            anyhow::anyhow!("{}", e.to_string().replacen("rgb camera", "camera", 1))
        })?;
        for (k, v) in device::describe(&cam) {
            println!("{k:<40} {v}");
        }
        return Ok(());
    }
    let found = device::list();
    if found.is_empty() {
        eprintln!("no GenICam camera found (GigE Vision cameras must be on a subnet of one of this machine's interfaces)");
        return Ok(());
    }
    println!(
        "{:<40} {:<16} {:<16} {:<16} protocol",
        "id", "model", "serial", "address"
    );
    for d in found {
        println!(
            "{:<40} {:<16} {:<16} {:<16} {}",
            d.id, d.model, d.serial, d.address, d.protocol
        );
    }
    Ok(())
}

#[derive(Args, Debug)]
pub struct RecordArgs {
    /// New recording directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Stop after this many frame pairs.
    #[arg(long, conflicts_with = "seconds")]
    pub frames: Option<u64>,
    /// Stop after this many seconds.
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Configuration file [default: as for `run`].
    #[arg(long)]
    pub config: Option<PathBuf>,
    #[command(flatten)]
    pub cameras: CameraOverrides,
}

pub fn record(a: &RecordArgs) -> Result<()> {
    if a.frames.is_none() && a.seconds.is_none() {
        bail!("say how much to record: --frames N or --seconds S");
    }
    if let Some(s) = a.seconds {
        if !(s > 0.0 && s.is_finite()) {
            bail!("--seconds {s}: must be a positive number of seconds");
        }
    }
    let mut recorder = PairRecorder::new(&a.out)?;
    let common = super::CommonArgs {
        config: a.config.clone(),
        calibration: None,
        floor: None,
        segmenter: None,
    };
    let mut cfg = super::load_config(&common)?;
    apply_camera_overrides(&mut cfg, &a.cameras)?;
    if cfg.source.kind != SourceKind::Cameras {
        cfg.source.kind = SourceKind::Cameras;
        cfg.validate(std::path::Path::new("(record)")).context("`record` needs source.rgb.camera and source.tof.camera, or --rgb-camera and --tof-camera")?;
    }
    let stop = Stop::from_flag(super::signals::stop_flag(None));
    let mut source = CameraSource::start(&cfg.source);
    let bar = super::progress::bar(a.frames, "recording", "pairs");
    let mut started: Option<Instant> = None;
    let deadline = a.seconds.map(Duration::from_secs_f64);
    while !stop.is_set() {
        if a.frames.is_some_and(|n| recorder.len() as u64 >= n)
            || started.zip(deadline).is_some_and(|(s, d)| s.elapsed() >= d)
        {
            break;
        }
        match source.next_pair(&stop) {
            None => break,
            Some(Err(e @ SourceError::CameraLost { .. })) => {
                bar.set_message(format!("waiting: {e}"));
                tracing::warn!("{e}");
            }
            Some(Err(e)) => tracing::warn!("skipped {}", oresight::errors::chain(&e)),
            Some(Ok(pair)) => {
                started.get_or_insert_with(Instant::now);
                recorder.write(&pair)?;
                bar.inc(1);
                bar.set_message(String::new());
            }
        }
    }
    bar.finish_and_clear();
    let stats = source.stats();
    drop(source);
    let n = recorder.len();
    let Some(layout) = recorder.finish()? else {
        bail!(
            "no frame pair was recorded (see the warnings above); {} holds nothing",
            a.out.display()
        );
    };
    let c = |s: &oresight::source::camera::acquire::CameraStats| {
        use std::sync::atomic::Ordering::Relaxed;
        format!(
            "{} frames, {} lost, {} incomplete, {} missing packets, {} resent",
            s.frames.load(Relaxed),
            s.lost_frames.load(Relaxed),
            s.failed_buffers.load(Relaxed),
            s.missing_packets.load(Relaxed),
            s.resent_packets.load(Relaxed)
        )
    };
    eprintln!(
        "recorded {n} pairs into {}; rgb: {}; tof: {}",
        layout.root.display(),
        c(&stats.rgb),
        c(&stats.tof)
    );
    Ok(())
}
