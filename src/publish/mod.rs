//! Where results go. Every sink receives the same `Processed` frame; a sink
//! that fails is logged and counted, and the others (and the daemon) go on.
//! Network publishers (JSON Lines over TCP, MQTT, HTTP) come with their
//! issue; the sinks here are the ones a replay run needs.

use crate::result::FrameResult;
use image::{ImageBuffer, Luma};
use std::io::Write;
use std::path::{Path, PathBuf};

pub mod overlay;
pub mod record;
pub use overlay::OverlayDir;
pub use record::RecordSink;

/// One processed frame pair: its result and its label image.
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
    pub pair: Option<std::sync::Arc<crate::frame::FramePair>>,
}

#[derive(Debug, thiserror::Error)]
#[error("publisher {sink}: {msg}")]
pub struct PublishError {
    pub sink: String,
    pub msg: String,
}

pub trait Sink: Send {
    fn name(&self) -> String;
    fn publish(&mut self, frame: &Processed) -> Result<(), PublishError>;
    fn finish(&mut self) -> Result<(), PublishError> {
        Ok(())
    }
}

fn err(sink: &dyn Sink, e: impl std::fmt::Display) -> PublishError {
    PublishError {
        sink: sink.name(),
        msg: e.to_string(),
    }
}

/// One JSON object per line, to a writer (a file or standard output).
pub struct JsonLines<W: Write + Send> {
    name: String,
    out: W,
}

impl JsonLines<std::io::BufWriter<std::fs::File>> {
    pub fn create(path: &Path) -> Result<Self, PublishError> {
        let file = std::fs::File::create(path).map_err(|e| PublishError {
            sink: format!("results file {}", path.display()),
            msg: format!("cannot create: {e}"),
        })?;
        Ok(JsonLines {
            name: format!("results file {}", path.display()),
            out: std::io::BufWriter::new(file),
        })
    }
}

impl JsonLines<std::io::Stdout> {
    pub fn stdout() -> Self {
        JsonLines {
            name: "stdout".into(),
            out: std::io::stdout(),
        }
    }
}

impl<W: Write + Send> Sink for JsonLines<W> {
    fn name(&self) -> String {
        self.name.clone()
    }
    fn publish(&mut self, frame: &Processed) -> Result<(), PublishError> {
        let line = serde_json::to_string(&frame.result).map_err(|e| err(self, e))?;
        // A whole line per frame, at once: a result held in a buffer is late
        // for a controller, and lost if the process is killed.
        writeln!(self.out, "{line}")
            .and_then(|_| self.out.flush())
            .map_err(|e| err(self, e))
    }
    fn finish(&mut self) -> Result<(), PublishError> {
        self.out.flush().map_err(|e| err(self, e))
    }
}

/// `DIR/NNNNNN.png`: the 16-bit label image of every frame.
pub struct LabelDir {
    dir: PathBuf,
}

impl LabelDir {
    pub fn create(dir: &Path) -> Result<Self, PublishError> {
        std::fs::create_dir_all(dir).map_err(|e| PublishError {
            sink: format!("label directory {}", dir.display()),
            msg: format!("cannot create: {e}"),
        })?;
        Ok(LabelDir {
            dir: dir.to_path_buf(),
        })
    }
}

impl Sink for LabelDir {
    fn name(&self) -> String {
        format!("label directory {}", self.dir.display())
    }
    fn publish(&mut self, frame: &Processed) -> Result<(), PublishError> {
        let img: ImageBuffer<Luma<u16>, Vec<u16>> =
            ImageBuffer::from_raw(frame.width, frame.height, frame.labels.full())
                .ok_or_else(|| err(self, "label buffer does not match the image size"))?;
        let path = self.dir.join(format!("{:06}.png", frame.result.frame));
        img.save(&path)
            .map_err(|e| err(self, format!("{}: {e}", path.display())))
    }
}
