//! One camera's acquisition thread: open and configure the camera, stream
//! it, and when it goes silent or cannot be found, report it lost and try
//! again with a capped backoff, writing the whole configuration anew each
//! time. Aravis' receive thread is never kept waiting: every buffer is
//! copied out and queued again at once; the copy then goes to the pairing
//! side over a bounded channel, dropped (and counted) when that is full.

use super::device::{Device, DeviceInfo};
use super::frame_ids::FrameIdTracker;
use crate::config::{CameraRole, CameraSettings};
use crate::source::Stop;
use aravis::glib::prelude::*;
use aravis::prelude::*;
use crossbeam_channel::{Sender, TrySendError};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// One frame as a camera delivered it, copied out of Aravis' buffer.
#[derive(Clone, Debug)]
pub struct RawFrame {
    pub data: Vec<u8>,
    pub width: u32,
    pub height: u32,
    pub frame_id: u64,
    /// The camera's own timestamp (0 when the camera gives none).
    pub camera_ts_ns: u64,
    /// When the host completed the frame (Aravis' system timestamp).
    pub host_ts_ns: u64,
    pub arrived: Instant,
}

/// What a camera thread tells the source.
#[derive(Debug)]
pub enum CameraEvent {
    /// Configured and streaming.
    Up(CameraRole, Box<DeviceInfo>),
    Frame(CameraRole, RawFrame),
    /// Gone (or not found): the reason; retries go on.
    Lost(CameraRole, String),
}

/// Counters of one camera, readable while the daemon runs; cumulative
/// over reconnections.
#[derive(Debug, Default)]
pub struct CameraStats {
    pub streaming: AtomicBool,
    /// Complete frames received.
    pub frames: AtomicU64,
    /// Buffers Aravis returned incomplete (missing packets, timeouts).
    pub failed_buffers: AtomicU64,
    /// Frames the camera sent that never arrived (gaps in the frame ids).
    pub lost_frames: AtomicU64,
    /// Frames Aravis had no free buffer for.
    pub underruns: AtomicU64,
    pub missing_packets: AtomicU64,
    pub resent_packets: AtomicU64,
    /// Frames dropped because the pairing side was busy.
    pub dropped: AtomicU64,
    /// Times the camera was opened and configured.
    pub connects: AtomicU64,
    /// Failed attempts to open or configure it.
    pub failed_attempts: AtomicU64,
    pub losses: AtomicU64,
    /// Time spent streaming, milliseconds (frames / this = the camera's rate).
    pub streamed_ms: AtomicU64,
}

/// Capped exponential backoff between attempts.
#[derive(Clone, Debug)]
pub struct Backoff {
    min: Duration,
    max: Duration,
    next: Duration,
}

impl Backoff {
    pub fn new(min: Duration, max: Duration) -> Self {
        Backoff {
            min,
            max: max.max(min),
            next: min,
        }
    }

    /// The wait before the next attempt; doubles up to the cap.
    pub fn next_wait(&mut self) -> Duration {
        let d = self.next;
        self.next = (self.next * 2).min(self.max);
        d
    }

    pub fn reset(&mut self) {
        self.next = self.min;
    }
}

/// How a streaming session ended.
enum Ended {
    Stopped,
    Lost(String),
}

/// Aravis' per-stream counters, added to the cumulative ones (its failure
/// count is `CameraStats::failed_buffers`, counted as buffers are popped).
#[derive(Debug, Default, Clone, Copy)]
pub struct StreamCounts {
    underruns: u64,
    missing: u64,
    resent: u64,
    streamed_ms: u64,
}

impl StreamCounts {
    fn add(self, o: StreamCounts) -> StreamCounts {
        StreamCounts {
            underruns: self.underruns + o.underruns,
            missing: self.missing + o.missing,
            resent: self.resent + o.resent,
            streamed_ms: self.streamed_ms + o.streamed_ms,
        }
    }
}

pub struct CameraThread {
    pub settings: CameraSettings,
    pub ptp: bool,
    pub lost_after: Duration,
    pub backoff: Backoff,
    pub tx: Sender<CameraEvent>,
    pub stats: Arc<CameraStats>,
    pub stop: Stop,
    /// Aravis' counters of the streams that have ended.
    pub done: StreamCounts,
}

/// How long one pop waits: the bound on noticing `stop`.
const POP_TIMEOUT: Duration = Duration::from_millis(50);

impl CameraThread {
    pub fn run(mut self) {
        let role = self.settings.role;
        let mut reported_lost = false;
        while !self.stop.is_set() {
            match Device::open_configured(&self.settings, self.ptp) {
                Err(e) => {
                    self.stats.failed_attempts.fetch_add(1, Ordering::Relaxed);
                    let wait = self.backoff.next_wait();
                    if !reported_lost {
                        reported_lost = true;
                        let _ = self.tx.send(CameraEvent::Lost(role, e.to_string()));
                    }
                    tracing::warn!("{e}; retrying in {:.1} s", wait.as_secs_f64());
                    if self.stop.sleep(wait) {
                        break;
                    }
                }
                Ok(dev) => {
                    self.backoff.reset();
                    let ended = self.stream(&dev);
                    drop(dev);
                    match ended {
                        Ended::Stopped => break,
                        Ended::Lost(_) => reported_lost = true,
                    }
                }
            }
        }
        self.stats.streaming.store(false, Ordering::Relaxed);
    }

    fn stream(&mut self, dev: &Device) -> Ended {
        let role = self.settings.role;
        let stream = match dev.start_stream(&self.settings) {
            Ok(s) => s,
            Err(e) => {
                self.report_lost(&e.to_string());
                return Ended::Lost(e.to_string());
            }
        };
        let control_lost = Arc::new(AtomicBool::new(false));
        if let Some(d) = dev.camera.device() {
            let flag = control_lost.clone();
            d.connect_control_lost(move |_| flag.store(true, Ordering::Relaxed));
        }
        self.stats.connects.fetch_add(1, Ordering::Relaxed);
        self.stats.streaming.store(true, Ordering::Relaxed);
        tracing::info!(
            "{} camera {}: {} serial {} at {} streaming {}x{} {}",
            role.name(),
            self.settings.camera,
            dev.info.model,
            dev.info.serial,
            dev.info.address,
            dev.info.width,
            dev.info.height,
            dev.info.pixel_format
        );
        let _ = self
            .tx
            .send(CameraEvent::Up(role, Box::new(dev.info.clone())));
        let gv = stream.clone().downcast::<aravis::GvStream>().ok();
        let mut ids = FrameIdTracker::default();
        let started = Instant::now();
        let mut last_frame = started;
        let mut last_stats = Instant::now();
        let ended = loop {
            if self.stop.is_set() {
                break Ended::Stopped;
            }
            if control_lost.load(Ordering::Relaxed) {
                break Ended::Lost("control lost (no heartbeat answer)".into());
            }
            if let Some(buf) = stream.timeout_pop_buffer(POP_TIMEOUT.as_micros() as u64) {
                let ok = buf.status() == aravis::BufferStatus::Success;
                let frame = ok.then(|| {
                    let (ptr, len) = buf.data();
                    let n = (dev.info.payload as usize).min(len);
                    RawFrame {
                        data: unsafe { std::slice::from_raw_parts(ptr, n) }.to_vec(),
                        width: buf.image_width().max(0) as u32,
                        height: buf.image_height().max(0) as u32,
                        frame_id: buf.frame_id(),
                        camera_ts_ns: buf.timestamp(),
                        host_ts_ns: buf.system_timestamp(),
                        arrived: Instant::now(),
                    }
                });
                stream.push_buffer(buf);
                match frame {
                    Some(f) if f.data.len() as u64 == dev.info.payload => {
                        if ids.last().is_none() {
                            tracing::debug!(
                                "{} camera: first frame {} ms after the stream started",
                                role.name(),
                                started.elapsed().as_millis()
                            );
                        }
                        last_frame = Instant::now();
                        let missed = ids.observe(f.frame_id);
                        self.stats.lost_frames.fetch_add(missed, Ordering::Relaxed);
                        self.stats.frames.fetch_add(1, Ordering::Relaxed);
                        match self.tx.try_send(CameraEvent::Frame(role, f)) {
                            Ok(()) => {}
                            Err(TrySendError::Full(_)) => {
                                self.stats.dropped.fetch_add(1, Ordering::Relaxed);
                            }
                            Err(TrySendError::Disconnected(_)) => break Ended::Stopped,
                        }
                    }
                    _ => {
                        self.stats.failed_buffers.fetch_add(1, Ordering::Relaxed);
                    }
                }
            } else if last_frame.elapsed() > self.lost_after {
                break Ended::Lost(format!(
                    "no frame for {} ms",
                    last_frame.elapsed().as_millis()
                ));
            }
            if last_stats.elapsed() > Duration::from_millis(500) {
                self.read_counts(&stream, gv.as_ref(), started);
                last_stats = Instant::now();
            }
        };
        let last = self.read_counts(&stream, gv.as_ref(), started);
        self.done = self.done.add(last);
        self.stats.streaming.store(false, Ordering::Relaxed);
        match &ended {
            // Commands to a camera that is gone wait for GVCP's retries
            // (seconds): report the loss first, and do not stop it.
            Ended::Lost(why) => self.report_lost(why),
            Ended::Stopped => {
                let _ = dev.camera.stop_acquisition();
            }
        }
        ended
    }

    fn report_lost(&self, why: &str) {
        self.stats.losses.fetch_add(1, Ordering::Relaxed);
        tracing::warn!(
            "{} camera {}: lost: {why}; reconnecting",
            self.settings.role.name(),
            self.settings.camera
        );
        let _ = self
            .tx
            .send(CameraEvent::Lost(self.settings.role, why.to_string()));
    }

    /// Reads Aravis' counters of this stream (each new stream counts from
    /// 0) and stores them on top of the finished streams' totals.
    fn read_counts(
        &self,
        stream: &aravis::Stream,
        gv: Option<&aravis::GvStream>,
        started: Instant,
    ) -> StreamCounts {
        let (_, _, underruns) = stream.statistics();
        let (resent, missing) = gv.map(|g| g.statistics()).unwrap_or((0, 0));
        let streamed_ms = started.elapsed().as_millis() as u64;
        let now = StreamCounts {
            underruns,
            missing,
            resent,
            streamed_ms,
        };
        let (s, d) = (&self.stats, &self.done);
        s.streamed_ms
            .store(d.streamed_ms + now.streamed_ms, Ordering::Relaxed);
        s.underruns
            .store(d.underruns + now.underruns, Ordering::Relaxed);
        s.missing_packets
            .store(d.missing + now.missing, Ordering::Relaxed);
        s.resent_packets
            .store(d.resent + now.resent, Ordering::Relaxed);
        now
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_doubles_to_its_cap_and_resets() {
        let mut b = Backoff::new(Duration::from_millis(250), Duration::from_secs(1));
        let waits: Vec<u128> = (0..5).map(|_| b.next_wait().as_millis()).collect();
        assert_eq!(waits, [250, 500, 1000, 1000, 1000]);
        b.reset();
        assert_eq!(b.next_wait().as_millis(), 250);
    }
}
