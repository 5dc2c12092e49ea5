//! `oresight simulate camera`: serves a recording as a fake Triton or
//! Helios2 on one address until SIGINT/SIGTERM, for the camera tests and for
//! trying a site's configuration without its cameras.

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use oresight::fake_camera::{FakeCamera, FakeCameraOptions, FakeKind};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Duration;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum CameraKindArg {
    /// The RGB camera (BayerRG8 or RGB8, the recording's size).
    Triton,
    /// The ToF camera (Coord3D_ABCY16, with the recording's Scan3d scale and offset).
    Helios2,
}

#[derive(Args, Debug)]
pub struct FakeCameraArgs {
    /// Recording whose frames the camera sends (rgb/ for the Triton, tof/ for the Helios2).
    #[arg(long)]
    pub recording: PathBuf,
    #[arg(long, value_enum)]
    pub kind: CameraKindArg,
    /// Address (or interface name) to answer on. Discovery broadcasts reach
    /// every interface: on a shared machine use a private network namespace.
    #[arg(long, default_value = "127.0.0.1")]
    pub address: String,
    /// DeviceSerialNumber (at most 15 characters) [default: the recording's serial].
    #[arg(long)]
    pub serial: Option<String>,
    /// Share of stream packets dropped on purpose, 0 to 1.
    #[arg(long, default_value_t = 0.0)]
    pub lost_ratio: f64,
}

pub fn serve(a: &FakeCameraArgs) -> Result<()> {
    let kind = match a.kind {
        CameraKindArg::Triton => FakeKind::Triton,
        CameraKindArg::Helios2 => FakeKind::Helios2,
    };
    let meta = oresight::recording::read_meta(&oresight::recording::Layout::new(&a.recording))
        .with_context(|| format!("cannot serve {}", a.recording.display()))?;
    let serial = a.serial.clone().unwrap_or_else(|| match kind {
        FakeKind::Triton => meta.rgb.camera.serial.clone(),
        FakeKind::Helios2 => meta.tof.camera.serial.clone(),
    });
    let opts = FakeCameraOptions {
        kind,
        address: a.address.clone(),
        serial: serial.chars().take(15).collect(),
        lost_ratio: a.lost_ratio,
    };
    let camera = FakeCamera::start(&opts, &a.recording)?;
    eprintln!(
        "fake {} serial {} on {}: {} frame(s) of {}{}",
        kind.model(),
        opts.serial,
        opts.address,
        camera.frames,
        a.recording.display(),
        if a.lost_ratio > 0.0 {
            format!(", dropping {:.1}% of packets", a.lost_ratio * 100.0)
        } else {
            String::new()
        }
    );
    let stop = super::signals::stop_flag(None);
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(50));
    }
    let (filled, mismatched) = camera.filled();
    let (fps, packet, w, h) = camera.settings();
    eprintln!(
        "settings at exit: AcquisitionFrameRate {fps:.2}, GevSCPSPacketSize {packet}, {w}x{h}"
    );
    eprintln!(
        "sent {filled} frame(s){}",
        if mismatched > 0 {
            format!(", {mismatched} black (the region or pixel format asked for is not the recording's)")
        } else {
            String::new()
        }
    );
    Ok(())
}
