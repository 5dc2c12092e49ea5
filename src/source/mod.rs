//! Where frame pairs come from: a recording (replay) or the two GigE
//! Vision cameras (camera). A source hands out pairs one by one; the
//! capture stage in `pipeline` decides what happens when downstream is busy.

pub mod camera;
pub mod pace;
pub mod replay;

pub use camera::CameraSource;
pub use replay::ReplaySource;

use crate::frame::FramePair;
use crate::recording::RecordingMeta;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// One frame was bad; the source goes on with the next.
    #[error("frame {index}")]
    Frame {
        index: u64,
        #[source]
        source: FrameError,
    },
    /// A camera is gone (or was never found): a change of state, reported
    /// once; the source keeps retrying and delivers nothing meanwhile.
    #[error("{camera} lost: {msg}")]
    CameraLost { camera: String, msg: String },
}

/// What was wrong with one frame.
#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    /// A recording's file (missing, corrupt, wrong size).
    #[error(transparent)]
    Recording(#[from] crate::recording::RecordingError),
    /// A camera's bytes do not make the frame it said it sends.
    #[error("{0}")]
    Undecodable(String),
}

/// A request to stop, shared between threads; waits on it end within
/// `Stop::SLICE` of the request.
#[derive(Clone, Debug, Default)]
pub struct Stop(Arc<AtomicBool>);

impl Stop {
    /// How often a wait looks at the flag.
    pub const SLICE: Duration = Duration::from_millis(20);

    pub fn new() -> Self {
        Stop::default()
    }

    /// A stop that follows an existing flag (a signal handler's).
    pub fn from_flag(flag: Arc<AtomicBool>) -> Self {
        Stop(flag)
    }

    pub fn set(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    pub fn is_set(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// Sleeps `d` unless stopped first; true when stopped.
    pub fn sleep(&self, d: Duration) -> bool {
        let until = Instant::now() + d;
        loop {
            if self.is_set() {
                return true;
            }
            let now = Instant::now();
            if now >= until {
                return false;
            }
            std::thread::sleep((until - now).min(Self::SLICE));
        }
    }
}

pub trait Source: Send {
    /// The cameras' geometry and metadata (a recording's `recording.toml`,
    /// or what the live cameras are configured to and report).
    fn meta(&self) -> &RecordingMeta;

    /// The next pair, an error for one bad frame (skip it and call again)
    /// or a lost camera (reported; call again, it keeps retrying), or
    /// `None` when the source has ended or `stop` was set. A wait inside
    /// ends within 100 ms of `stop`.
    fn next_pair(&mut self, stop: &Stop) -> Option<Result<FramePair, SourceError>>;

    /// A live source produces frames at its own pace and must never be
    /// blocked: when the pipeline is full, the oldest pending pair is dropped.
    /// A source that is not live waits, so no frame is lost.
    fn is_live(&self) -> bool;

    /// A live source that keeps only its newest pair while the pipeline is
    /// busy (replacing, and counting, older ones): the capture stage asks it
    /// for a pair only when there is room downstream, so no stale pair is
    /// decoded. A source that is not live does not; a real-time replay does.
    fn holds_latest(&self) -> bool {
        false
    }

    /// Pairs the source itself dropped so far (see `holds_latest`).
    fn dropped(&self) -> u64 {
        0
    }

    /// How many pairs the source will produce, when known (progress bars).
    fn expected_frames(&self) -> Option<u64> {
        None
    }
}

/// Proves libaravis is linked and loadable without touching any network:
/// asks the library for its GObject camera type (no discovery, no sockets).
pub fn aravis_linked() -> String {
    use aravis::glib::prelude::StaticType;
    aravis::Camera::static_type().name().to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_sleep_ends_when_stopped_from_another_thread() {
        let stop = Stop::new();
        let s = stop.clone();
        let sleeper = std::thread::spawn(move || s.sleep(Duration::from_secs(3600)));
        std::thread::sleep(Duration::from_millis(30));
        stop.set();
        assert!(sleeper.join().unwrap(), "stopped, not elapsed");
        assert!(
            !Stop::new().sleep(Duration::from_millis(1)),
            "an unstopped sleep elapses"
        );
    }
}
