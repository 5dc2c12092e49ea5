//! The live source: the Triton and the Helios2 over GigE Vision (Aravis).
//! One acquisition thread per camera (`acquire`) streams, recovers and
//! counts; a pairing thread pairs their frames by time (`pairing`) and keeps
//! only the newest pair; `next_pair` decodes that one into a `FramePair`
//! (demosaicing BayerRG8 on the host). A pair replaced before it was taken
//! is counted as dropped: stale pairs are never decoded. A lost camera is
//! reported once, and nothing is published until both cameras stream again.

pub mod acquire;
pub mod device;
pub mod frame_ids;
pub mod pairing;

pub use self::acquire::CameraStats;
use self::acquire::{Backoff, CameraEvent, CameraThread, RawFrame};
use self::device::DeviceInfo;
use self::pairing::{Matched, Pairer, Stamped};
use super::{SourceError, Stop};
use crate::config::{CameraRole, CameraSettings, LinkConfig, SourceConfig, TimestampMode};
use crate::frame::{Abcy, FramePair, RgbFrame, TofFrame, TofScale};
use crate::recording::{self, CameraId, RecordingMeta, RgbMeta, RgbPixelFormat, TofMeta};
use crossbeam_channel::{bounded, Receiver, RecvTimeoutError};
use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

/// Counters of the live source, readable while the daemon runs.
#[derive(Debug, Default)]
pub struct SourceStats {
    pub rgb: Arc<CameraStats>,
    pub tof: Arc<CameraStats>,
    pub paired: AtomicU64,
    pub unmatched_rgb: AtomicU64,
    pub unmatched_tof: AtomicU64,
}

impl SourceStats {
    /// One line per camera and one for pairing, for the end of a run.
    pub fn report(&self) -> String {
        let c = |name: &str, s: &CameraStats| {
            let l = |a: &AtomicU64| a.load(Ordering::Relaxed);
            let fps = l(&s.frames) as f64 / (l(&s.streamed_ms) as f64 / 1000.0).max(1e-3);
            format!(
                "{name} camera: {} frames ({fps:.1}/s while streaming), {} lost (frame ids), {} incomplete, {} underruns, {} missing and {} resent packets, {} dropped (pairing busy); connected {} time(s), {} failed attempt(s), lost {} time(s)",
                l(&s.frames), l(&s.lost_frames), l(&s.failed_buffers), l(&s.underruns), l(&s.missing_packets), l(&s.resent_packets), l(&s.dropped), l(&s.connects), l(&s.failed_attempts), l(&s.losses)
            )
        };
        format!(
            "{}\n{}\npairs: {} paired, {} RGB and {} ToF frames unmatched",
            c("rgb", &self.rgb),
            c("tof", &self.tof),
            self.paired.load(Ordering::Relaxed),
            self.unmatched_rgb.load(Ordering::Relaxed),
            self.unmatched_tof.load(Ordering::Relaxed)
        )
    }

    pub fn camera(&self, role: CameraRole) -> &CameraStats {
        match role {
            CameraRole::Rgb => &self.rgb,
            CameraRole::Tof => &self.tof,
        }
    }
}

/// Which clock the pairs are made by.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Clock {
    Camera,
    Host,
}

/// Frames queued between a camera thread and the pairing thread.
const EVENT_QUEUE: usize = 8;
/// Frames of one camera waiting for a partner.
const MAX_PENDING: usize = 4;

fn slot(role: CameraRole) -> usize {
    match role {
        CameraRole::Rgb => 0,
        CameraRole::Tof => 1,
    }
}

/// What the pairing thread hands to `next_pair`.
#[derive(Default)]
struct Handover {
    /// Lost cameras, in order: never dropped.
    lost: VecDeque<SourceError>,
    /// The newest pair not yet taken, with the metadata it was taken under.
    pair: Option<(Matched<RawFrame, RawFrame>, Arc<RecordingMeta>)>,
    /// Pairs replaced before anyone took them.
    dropped: u64,
}

#[derive(Default)]
struct Latest {
    handover: Mutex<Handover>,
    ready: Condvar,
}

impl Latest {
    fn lock(&self) -> std::sync::MutexGuard<'_, Handover> {
        self.handover.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// The pairing thread's state: which cameras stream, their metadata, the
/// clock, and the frames waiting for a partner.
struct PairingSide {
    settings: [CameraSettings; 2],
    link: LinkConfig,
    meta: RecordingMeta,
    shared_meta: Arc<RecordingMeta>,
    pairer: Pairer<RawFrame, RawFrame>,
    up: [Option<DeviceInfo>; 2],
    clock: Clock,
    warned_zero_ts: bool,
    stats: Arc<SourceStats>,
    latest: Arc<Latest>,
}

impl PairingSide {
    fn run(mut self, rx: Receiver<CameraEvent>, stop: Stop) {
        while !stop.is_set() {
            match rx.recv_timeout(Stop::SLICE) {
                Ok(CameraEvent::Up(role, info)) => self.on_up(role, *info),
                Ok(CameraEvent::Frame(role, f)) => self.on_frame(role, f),
                Ok(CameraEvent::Lost(role, why)) => self.on_lost(role, why),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => break,
            }
        }
    }

    fn on_lost(&mut self, role: CameraRole, why: String) {
        self.up[slot(role)] = None;
        // Nothing that was waiting may pair with what comes after.
        self.pairer.clear();
        let mut h = self.latest.lock();
        h.pair = None;
        h.lost.push_back(SourceError::CameraLost {
            camera: format!(
                "{} camera {}",
                role.name(),
                self.settings[slot(role)].camera
            ),
            msg: why,
        });
        self.latest.ready.notify_all();
    }

    fn on_up(&mut self, role: CameraRole, info: DeviceInfo) {
        match role {
            CameraRole::Rgb => {
                self.meta.rgb.camera.model = info.model.clone();
                self.meta.rgb.camera.serial = info.serial.clone();
            }
            CameraRole::Tof => {
                let m = &mut self.meta.tof;
                m.camera.model = info.model.clone();
                m.camera.serial = info.serial.clone();
                if let Some(t) = &info.tof {
                    m.scale_mm = t.scale_mm;
                    m.offset_mm = t.offset_mm;
                    m.invalid_raw = t.invalid_raw;
                    m.calib_focal_length_px = t.focal_length_px;
                    m.calib_optical_center_px = t.optical_center_px;
                    m.calib_lens_distortion = t.lens_distortion;
                    m.operating_mode = t.operating_mode.clone();
                }
            }
        }
        self.up[slot(role)] = Some(info);
        if let [Some(r), Some(t)] = &self.up {
            self.clock = choose_clock(
                self.link.timestamps,
                r.ptp_status.as_deref(),
                t.ptp_status.as_deref(),
            );
            let name = match self.clock {
                Clock::Camera => "camera",
                Clock::Host => "host",
            };
            self.meta.rgb.settings.timestamps = Some(name.into());
            self.meta.tof.settings.timestamps = Some(name.into());
            tracing::info!(
                "both cameras streaming (PtpStatus rgb {}, tof {}); pairing by {name} timestamps within {} ms",
                r.ptp_status.as_deref().unwrap_or("n/a"),
                t.ptp_status.as_deref().unwrap_or("n/a"),
                self.link.pair_tolerance_ms
            );
        }
        self.shared_meta = Arc::new(self.meta.clone());
    }

    /// The timestamp a frame is paired by.
    fn stamp(&mut self, f: &RawFrame) -> u64 {
        if self.clock == Clock::Camera {
            if f.camera_ts_ns != 0 {
                return f.camera_ts_ns;
            }
            if !self.warned_zero_ts {
                self.warned_zero_ts = true;
                tracing::warn!(
                    "a camera sent timestamp 0; pairing such frames by host arrival time"
                );
            }
        }
        f.host_ts_ns
    }

    fn on_frame(&mut self, role: CameraRole, f: RawFrame) {
        if self.up.iter().any(Option::is_none) {
            // The other camera is lost: nothing to pair with, nothing stale kept.
            return;
        }
        let stamped = Stamped {
            ts_ns: self.stamp(&f),
            item: f,
        };
        let matched = match role {
            CameraRole::Rgb => self.pairer.push_rgb(stamped),
            CameraRole::Tof => self.pairer.push_tof(stamped),
        };
        self.stats
            .paired
            .fetch_add(matched.len() as u64, Ordering::Relaxed);
        self.stats
            .unmatched_rgb
            .store(self.pairer.unmatched_rgb, Ordering::Relaxed);
        self.stats
            .unmatched_tof
            .store(self.pairer.unmatched_tof, Ordering::Relaxed);
        if let Some(newest) = matched.into_iter().last() {
            let mut h = self.latest.lock();
            if h.pair.replace((newest, self.shared_meta.clone())).is_some() {
                h.dropped += 1;
            }
            self.latest.ready.notify_all();
        }
    }
}

pub struct CameraSource {
    /// The metadata of the last pair handed out (the configured cameras' until then).
    meta: RecordingMeta,
    latest: Arc<Latest>,
    threads: Vec<std::thread::JoinHandle<()>>,
    own_stop: Stop,
    stats: Arc<SourceStats>,
    sequence: u64,
}

/// The recording metadata the configured cameras will produce; camera
/// reports (model, serial, Scan3d scale) replace the guesses as they come.
fn configured_meta(rgb: &CameraSettings, tof: &CameraSettings) -> RecordingMeta {
    let scale = TofScale::default();
    RecordingMeta {
        format: recording::FORMAT.into(),
        description: "live cameras".into(),
        rgb: RgbMeta {
            camera: CameraId {
                width: rgb.width,
                height: rgb.height,
                ..CameraId::default()
            },
            pixel_format: if rgb.pixel_format == "RGB8" {
                RgbPixelFormat::RGB8
            } else {
                RgbPixelFormat::BayerRG8
            },
            settings: recording::CameraSettings {
                offset_x: Some(rgb.offset_x),
                offset_y: Some(rgb.offset_y),
                exposure_us: rgb.exposure_us,
                gain_db: rgb.gain_db,
                frame_rate_hz: Some(rgb.frame_rate_hz),
                packet_size: Some(rgb.packet_size),
                timestamps: None,
            },
        },
        tof: TofMeta {
            camera: CameraId {
                width: tof.width,
                height: tof.height,
                ..CameraId::default()
            },
            pixel_format: tof.pixel_format.clone(),
            scale_mm: scale.scale_mm,
            offset_mm: scale.offset_mm,
            invalid_raw: scale.invalid_raw,
            calib_focal_length_px: None,
            calib_optical_center_px: None,
            calib_lens_distortion: None,
            operating_mode: tof.operating_mode.clone(),
            settings: recording::CameraSettings {
                offset_x: Some(tof.offset_x),
                offset_y: Some(tof.offset_y),
                exposure_us: tof.exposure_us,
                gain_db: tof.gain_db,
                frame_rate_hz: Some(tof.frame_rate_hz),
                packet_size: Some(tof.packet_size),
                timestamps: None,
            },
        },
        board: None,
    }
}

impl CameraSource {
    /// Starts both acquisition threads and the pairing thread. Never fails
    /// on an absent camera: it is retried (and reported) until it comes.
    pub fn start(cfg: &SourceConfig) -> CameraSource {
        let settings = [
            cfg.rgb.resolve(CameraRole::Rgb),
            cfg.tof.resolve(CameraRole::Tof),
        ];
        let (tx, rx) = bounded(EVENT_QUEUE);
        let own_stop = Stop::new();
        let stats = Arc::new(SourceStats::default());
        let link = cfg.link.clone();
        let mut threads: Vec<_> = settings
            .iter()
            .map(|s| {
                let t = CameraThread {
                    settings: s.clone(),
                    ptp: link.ptp,
                    lost_after: Duration::from_millis(link.lost_after_ms),
                    backoff: Backoff::new(
                        Duration::from_millis(link.retry_min_ms),
                        Duration::from_millis(link.retry_max_ms),
                    ),
                    tx: tx.clone(),
                    stats: match s.role {
                        CameraRole::Rgb => stats.rgb.clone(),
                        CameraRole::Tof => stats.tof.clone(),
                    },
                    stop: own_stop.clone(),
                    done: Default::default(),
                };
                std::thread::Builder::new()
                    .name(format!("camera-{}", s.role.name()))
                    .spawn(move || t.run())
                    .expect("spawn a camera thread")
            })
            .collect();
        let meta = configured_meta(&settings[0], &settings[1]);
        let latest = Arc::new(Latest::default());
        let side = PairingSide {
            shared_meta: Arc::new(meta.clone()),
            meta: meta.clone(),
            pairer: Pairer::new((link.pair_tolerance_ms * 1e6) as u64, MAX_PENDING),
            settings,
            link,
            up: [None, None],
            clock: Clock::Host,
            warned_zero_ts: false,
            stats: stats.clone(),
            latest: latest.clone(),
        };
        let stop = own_stop.clone();
        threads.push(
            std::thread::Builder::new()
                .name("pairing".into())
                .spawn(move || side.run(rx, stop))
                .expect("spawn the pairing thread"),
        );
        CameraSource {
            meta,
            latest,
            threads,
            own_stop,
            stats,
            sequence: 0,
        }
    }

    pub fn stats(&self) -> Arc<SourceStats> {
        self.stats.clone()
    }

    fn decode(
        &mut self,
        mut m: Matched<RawFrame, RawFrame>,
        meta: Arc<RecordingMeta>,
    ) -> Result<FramePair, SourceError> {
        let index = self.sequence;
        self.sequence += 1;
        if *meta != self.meta {
            self.meta = (*meta).clone();
        }
        let bad = |msg: String| SourceError::Frame {
            index,
            source: super::FrameError::Undecodable(msg),
        };
        // The RGB bytes become the image buffer: no copy of 3-9 MB a pair.
        let rgb_bytes = std::mem::take(&mut m.rgb.item.data);
        let rgb_len = rgb_bytes.len();
        let (r, t) = (&m.rgb.item, &m.tof.item);
        let (w, h) = (meta.rgb.camera.width, meta.rgb.camera.height);
        if (r.width, r.height) != (w, h)
            || (t.width, t.height) != (meta.tof.camera.width, meta.tof.camera.height)
        {
            return Err(bad(format!(
                "frames of {}x{} and {}x{}, configured {w}x{h} and {}x{}",
                r.width, r.height, t.width, t.height, meta.tof.camera.width, meta.tof.camera.height
            )));
        }
        let image = decode_rgb(meta.rgb.pixel_format, w, h, rgb_bytes)
            .ok_or_else(|| bad(format!("RGB frame {} has {rgb_len} bytes", r.frame_id)))?;
        let raw = decode_abcy16(&t.data)
            .filter(|v| v.len() == (t.width * t.height) as usize)
            .ok_or_else(|| {
                bad(format!(
                    "ToF frame {} has {} bytes",
                    t.frame_id,
                    t.data.len()
                ))
            })?;
        Ok(FramePair {
            index,
            rgb: RgbFrame {
                frame_id: r.frame_id,
                ts_ns: m.rgb.ts_ns,
                image,
            },
            tof: TofFrame {
                frame_id: t.frame_id,
                ts_ns: m.tof.ts_ns,
                width: t.width,
                height: t.height,
                raw,
                scale: meta.tof.scale(),
            },
            arrived: r.arrived.max(t.arrived),
            meta,
        })
    }
}

/// PTP time pairs frames only when both cameras follow one master.
pub fn choose_clock(mode: TimestampMode, rgb_ptp: Option<&str>, tof_ptp: Option<&str>) -> Clock {
    let locked = |s: Option<&str>| matches!(s, Some("Master") | Some("Slave"));
    match mode {
        TimestampMode::Camera => Clock::Camera,
        TimestampMode::Host => Clock::Host,
        TimestampMode::Auto if locked(rgb_ptp) && locked(tof_ptp) => Clock::Camera,
        TimestampMode::Auto => {
            tracing::warn!(
                "the cameras' clocks are not related (PtpStatus rgb {}, tof {}): pairing by host arrival time; set source.link.ptp = true with a PTP grandmaster on the camera network",
                rgb_ptp.unwrap_or("n/a"),
                tof_ptp.unwrap_or("n/a")
            );
            Clock::Host
        }
    }
}

/// An RGB image from the Triton's bytes (demosaiced when BayerRG8).
pub fn decode_rgb(
    format: RgbPixelFormat,
    w: u32,
    h: u32,
    data: Vec<u8>,
) -> Option<image::RgbImage> {
    match format {
        RgbPixelFormat::RGB8 => image::RgbImage::from_raw(w, h, data),
        RgbPixelFormat::BayerRG8 => {
            image::GrayImage::from_raw(w, h, data).map(|m| crate::bayer::demosaic_rg8(&m))
        }
    }
}

/// Coord3D_ABCY16 pixels from the Helios2's bytes (16-bit little-endian).
pub fn decode_abcy16(data: &[u8]) -> Option<Vec<Abcy>> {
    if !data.len().is_multiple_of(8) {
        return None;
    }
    Some(
        data.chunks_exact(8)
            .map(|p| {
                let c = |i: usize| u16::from_le_bytes([p[2 * i], p[2 * i + 1]]);
                [c(0), c(1), c(2), c(3)]
            })
            .collect(),
    )
}

impl super::Source for CameraSource {
    fn meta(&self) -> &RecordingMeta {
        &self.meta
    }

    fn next_pair(&mut self, stop: &Stop) -> Option<Result<FramePair, SourceError>> {
        let mut h = self.latest.lock();
        loop {
            if stop.is_set() {
                return None;
            }
            if let Some(e) = h.lost.pop_front() {
                return Some(Err(e));
            }
            if let Some((m, meta)) = h.pair.take() {
                drop(h);
                return Some(self.decode(m, meta));
            }
            h = self
                .latest
                .ready
                .wait_timeout(h, Stop::SLICE)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
    }

    fn is_live(&self) -> bool {
        true
    }

    fn holds_latest(&self) -> bool {
        true
    }

    fn dropped(&self) -> u64 {
        self.latest.lock().dropped
    }
}

impl Drop for CameraSource {
    fn drop(&mut self) {
        self.own_stop.set();
        // A thread inside a blocking Aravis call (opening an absent camera)
        // may take a few seconds; do not hold the daemon's exit for it.
        let deadline = std::time::Instant::now() + Duration::from_secs(2);
        for t in self.threads.drain(..) {
            while !t.is_finished() && std::time::Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(10));
            }
            if t.is_finished() {
                let _ = t.join();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn abcy16_is_little_endian_in_four_components() {
        let px = decode_abcy16(&[1, 0, 0, 1, 0xff, 0xff, 7, 0]).unwrap();
        assert_eq!(px, vec![[1, 256, 65535, 7]]);
        assert!(decode_abcy16(&[0; 7]).is_none());
    }

    #[test]
    fn camera_time_only_with_both_cameras_locked() {
        assert_eq!(
            choose_clock(TimestampMode::Auto, Some("Slave"), Some("Master")),
            Clock::Camera
        );
        assert_eq!(
            choose_clock(TimestampMode::Auto, Some("Slave"), Some("Listening")),
            Clock::Host
        );
        assert_eq!(choose_clock(TimestampMode::Auto, None, None), Clock::Host);
        assert_eq!(
            choose_clock(TimestampMode::Camera, None, None),
            Clock::Camera
        );
        assert_eq!(
            choose_clock(TimestampMode::Host, Some("Slave"), Some("Slave")),
            Clock::Host
        );
    }
}
