//! Where results go. Every sink receives the same `Processed` frame on a
//! thread of its own (`fanout`); a sink that fails is logged and counted,
//! and the others (and the daemon) go on. Files and standard output here;
//! `tcp`, `http` and `mqtt` for the breaker's controller and the operators;
//! `build` makes them all from the `[publish]` config.

use crate::telemetry::SinkStats;
use image::{ImageBuffer, Luma};
use std::io::Write;
use std::path::{Path, PathBuf};

pub mod build;
pub mod clients;
pub mod fanout;
pub mod http;
pub mod mqtt;
pub mod overlay;
pub mod record;
pub mod tcp;
pub use crate::processed::Processed;
pub use fanout::{Overflow, Publishers};
pub use overlay::OverlayDir;
pub use record::RecordSink;

/// Any error a sink passes on as the cause of its own.
pub type Cause = Box<dyn std::error::Error + Send + Sync>;

/// A sink failed: which sink, what it was doing, and the error that made
/// it fail where there is one (kept as the `source`, printed once by
/// `errors::chain` or the CLI's `{:#}`).
#[derive(Debug, thiserror::Error)]
#[error("publisher {sink}: {what}")]
pub struct PublishError {
    pub sink: String,
    pub what: String,
    #[source]
    pub cause: Option<Cause>,
}

impl PublishError {
    /// A failure with nothing beneath it.
    pub fn new(sink: impl Into<String>, what: impl Into<String>) -> Self {
        PublishError {
            sink: sink.into(),
            what: what.into(),
            cause: None,
        }
    }

    /// A failure `cause` made.
    pub fn caused(
        sink: impl Into<String>,
        what: impl Into<String>,
        cause: impl Into<Cause>,
    ) -> Self {
        PublishError {
            sink: sink.into(),
            what: what.into(),
            cause: Some(cause.into()),
        }
    }
}

pub trait Sink: Send {
    /// What the sink is, for people: "results file /var/lib/...".
    fn name(&self) -> String;
    /// The kind of sink, for metrics labels (`tcp`, `mqtt`, ...).
    fn kind(&self) -> &'static str {
        "other"
    }
    /// Registers the sink's own counters (clients, broker state) once, at start.
    fn attach(&mut self, _stats: &SinkStats) {}
    fn publish(&mut self, frame: &std::sync::Arc<Processed>) -> Result<(), PublishError>;
    fn finish(&mut self) -> Result<(), PublishError> {
        Ok(())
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
        let file = std::fs::File::create(path)
            .map_err(|e| PublishError::caused(&name, "cannot create", e))?;
        let out = file
            .try_clone()
            .map_err(|e| PublishError::caused(&name, "cannot open twice", e))?;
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
    fn kind(&self) -> &'static str {
        if self.file.is_some() {
            "results_file"
        } else {
            "stdout"
        }
    }
    fn publish(&mut self, frame: &std::sync::Arc<Processed>) -> Result<(), PublishError> {
        let mut line = String::from(&*frame.json());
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
                let what = format!("frame {}", frame.result.frame);
                Err(PublishError::caused(self.name(), what, e))
            }
        }
    }
    fn finish(&mut self) -> Result<(), PublishError> {
        self.out
            .flush()
            .map_err(|e| PublishError::caused(self.name(), "cannot flush", e))
    }
}

/// Writes an image file whole or not at all: into a hidden file beside it,
/// renamed over the name only once complete (a full disk leaves no
/// truncated PNG behind). `save` writes the image to the path it is given.
pub fn save_whole(
    path: &Path,
    save: impl FnOnce(&Path) -> image::ImageResult<()>,
) -> Result<(), SaveError> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let part = path.with_file_name(format!(".part-{name}"));
    let done = save(&part)
        .map_err(Cause::from)
        .and_then(|_| std::fs::rename(&part, path).map_err(Cause::from));
    done.map_err(|source| {
        let _ = std::fs::remove_file(&part);
        SaveError {
            path: path.to_path_buf(),
            source,
        }
    })
}

/// An image that could not be written whole.
#[derive(Debug, thiserror::Error)]
#[error("{path}")]
pub struct SaveError {
    pub path: PathBuf,
    #[source]
    pub source: Cause,
}

/// `DIR/NNNNNN.png`: the 16-bit label image of every frame.
pub struct LabelDir {
    dir: PathBuf,
}

impl LabelDir {
    pub fn create(dir: &Path) -> Result<Self, PublishError> {
        std::fs::create_dir_all(dir).map_err(|e| {
            PublishError::caused(
                format!("label directory {}", dir.display()),
                "cannot create",
                e,
            )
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
    fn kind(&self) -> &'static str {
        "labels"
    }
    fn publish(&mut self, frame: &std::sync::Arc<Processed>) -> Result<(), PublishError> {
        let img: ImageBuffer<Luma<u16>, Vec<u16>> =
            ImageBuffer::from_raw(frame.width, frame.height, frame.labels.full()).ok_or_else(
                || PublishError::new(self.name(), "label buffer does not match the image size"),
            )?;
        let path = self
            .dir
            .join(crate::recording::frame_file(frame.result.frame, "png"));
        save_whole(&path, |p| img.save(p))
            .map_err(|e| PublishError::caused(self.name(), "cannot write", e))
    }
}
