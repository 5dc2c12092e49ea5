//! The daemon's own recorder (`publish.recording`): every processed pair,
//! raw frames and camera settings, into a new recording that `replay`
//! reads back bit-exactly.

use super::{Processed, PublishError, Sink};
use crate::record::{PairRecorder, WriteError};
use std::path::{Path, PathBuf};

pub struct RecordSink {
    dir: PathBuf,
    recorder: Option<PairRecorder>,
}

impl RecordSink {
    pub fn create(dir: &Path) -> Result<Self, PublishError> {
        let sink = |e: WriteError| {
            PublishError::caused(format!("recording {}", dir.display()), "cannot start", e)
        };
        Ok(RecordSink {
            dir: dir.to_path_buf(),
            recorder: Some(PairRecorder::new(dir).map_err(sink)?),
        })
    }

    fn err(&self, e: WriteError) -> PublishError {
        PublishError::caused(self.name(), "cannot record", e)
    }
}

impl Sink for RecordSink {
    fn name(&self) -> String {
        format!("recording {}", self.dir.display())
    }
    fn kind(&self) -> &'static str {
        "recording"
    }

    fn publish(&mut self, frame: &std::sync::Arc<Processed>) -> Result<(), PublishError> {
        let (Some(pair), Some(rec)) = (&frame.pair, self.recorder.as_mut()) else {
            return Ok(());
        };
        rec.write(pair).map_err(|e| self.err(e))
    }

    fn finish(&mut self) -> Result<(), PublishError> {
        match self.recorder.take() {
            Some(r) => r.finish().map(|_| ()).map_err(|e| self.err(e)),
            None => Ok(()),
        }
    }
}
