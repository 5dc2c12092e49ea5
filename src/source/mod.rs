//! Where frame pairs come from: a recording (replay) now, the Aravis
//! cameras later. A source hands out pairs one by one; the capture stage in
//! `pipeline` decides what happens when downstream is busy.

pub mod bayer;
pub mod replay;

pub use replay::ReplaySource;

use crate::frame::FramePair;

#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// One frame was bad; the source goes on with the next.
    #[error("frame {index}: {msg}")]
    Frame { index: u64, msg: String },
}

pub trait Source: Send {
    /// The next pair, an error for one bad frame (skip it and call again),
    /// or `None` when the source has ended.
    fn next_pair(&mut self) -> Option<Result<FramePair, SourceError>>;

    /// A live source produces frames at its own pace and must never be
    /// blocked: when the pipeline is full, the oldest pending pair is dropped.
    /// A source that is not live waits, so no frame is lost.
    fn is_live(&self) -> bool;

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
