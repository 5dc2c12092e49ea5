//! One processed frame pair as it leaves the analysis: the published result
//! (`result::FrameResult`), its label image and the pair it came from. Every
//! sink reads the same one, shared (`Arc`), never copied.

use crate::result::FrameResult;
use std::sync::{Arc, OnceLock};

#[derive(Clone, Debug)]
pub struct Processed {
    pub result: FrameResult,
    pub width: u32,
    pub height: u32,
    /// Region `id` per RGB pixel, 0 where no listed region is.
    pub labels: crate::classify::RockLabels,
    /// When the later frame of the pair reached the daemon.
    pub arrived: std::time::Instant,
    /// The frame pair the result was computed from (overlays, recording).
    pub pair: Option<Arc<crate::frame::FramePair>>,
    /// The result as one JSON object, made once for every sink that sends it.
    pub json: OnceLock<Arc<str>>,
}

impl Processed {
    /// The result object as JSON (no newline), serialised on first use.
    pub fn json(&self) -> Arc<str> {
        self.json
            .get_or_init(|| {
                serde_json::to_string(&self.result)
                    .expect("a result serialises")
                    .into()
            })
            .clone()
    }
}
