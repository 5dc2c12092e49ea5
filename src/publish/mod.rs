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

/// One JSON object per line, to a file or standard output. Each line goes
/// out whole when its frame is published: a result held in a buffer is late
/// for a controller, and lost if the process is killed. A line that cannot
/// be written whole (a full disk) is cut off the file again, so the file
/// never ends mid-object.
pub struct JsonLines {
    name: String,
    out: Box<dyn Write + Send>,
    /// The results file (shares `out`'s offset), to take back a part line.
    file: Option<std::fs::File>,
    /// Bytes of whole lines in the file.
    whole: u64,
}

impl JsonLines {
    pub fn create(path: &Path) -> Result<Self, PublishError> {
        let name = format!("results file {}", path.display());
        let file = std::fs::File::create(path).map_err(|e| PublishError {
            sink: name.clone(),
            msg: format!("cannot create: {e}"),
        })?;
        let out = file.try_clone().map_err(|e| PublishError {
            sink: name.clone(),
            msg: e.to_string(),
        })?;
        Ok(JsonLines {
            name,
            out: Box::new(out),
            file: Some(file),
            whole: 0,
        })
    }

    pub fn stdout() -> Self {
        JsonLines {
            name: "stdout".into(),
            out: Box::new(std::io::stdout()),
            file: None,
            whole: 0,
        }
    }

    /// After a failed write: back to the last whole line (best effort; a
    /// device such as /dev/full cannot be truncated).
    fn take_back_part_line(&mut self) {
        use std::io::Seek;
        if let Some(f) = &mut self.file {
            if f.set_len(self.whole).is_ok() {
                let _ = f.seek(std::io::SeekFrom::Start(self.whole));
            }
        }
    }
}

impl Sink for JsonLines {
    fn name(&self) -> String {
        self.name.clone()
    }
    fn publish(&mut self, frame: &Processed) -> Result<(), PublishError> {
        let mut line = serde_json::to_string(&frame.result).map_err(|e| err(self, e))?;
        line.push('\n');
        match self
            .out
            .write_all(line.as_bytes())
            .and_then(|_| self.out.flush())
        {
            Ok(()) => {
                self.whole += line.len() as u64;
                Ok(())
            }
            Err(e) => {
                self.take_back_part_line();
                Err(err(self, format!("frame {}: {e}", frame.result.frame)))
            }
        }
    }
    fn finish(&mut self) -> Result<(), PublishError> {
        self.out.flush().map_err(|e| err(self, e))
    }
}

/// Writes an image file whole or not at all: into a hidden file beside it,
/// renamed over the name only once complete (a full disk leaves no
/// truncated PNG behind). `save` writes the image to the path it is given.
pub fn save_whole(
    path: &Path,
    save: impl FnOnce(&Path) -> image::ImageResult<()>,
) -> Result<(), String> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let part = path.with_file_name(format!(".part-{name}"));
    match save(&part)
        .map_err(|e| e.to_string())
        .and_then(|_| std::fs::rename(&part, path).map_err(|e| e.to_string()))
    {
        Ok(()) => Ok(()),
        Err(e) => {
            let _ = std::fs::remove_file(&part);
            Err(format!("{}: {e}", path.display()))
        }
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
        save_whole(&path, |p| img.save(p)).map_err(|e| err(self, e))
    }
}
