//! Writes recordings in the `ore-recording/1` format: frame pairs as the
//! cameras delivered them, plus truth when the writer knows it (simulator).
//! Live-camera `record` and the daemon's `publish.recording` use it too.

use crate::calib::{file::calibration_toml, Calibration};
use crate::frame::Abcy;
use crate::recording::{self, FrameEntry, Layout, RecordingMeta, RgbPixelFormat, TruthFrame};
use image::{GrayImage, ImageBuffer, Luma, RgbImage};
use std::io::Write;
use std::path::{Path, PathBuf};

fn write_meta(layout: &Layout, meta: &RecordingMeta) -> Result<(), WriteError> {
    let text = toml::to_string(meta).map_err(|e| werr(&layout.meta(), e))?;
    std::fs::write(layout.meta(), text).map_err(|e| werr(&layout.meta(), e))
}

#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    #[error("{path}: cannot write")]
    Io {
        path: PathBuf,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    #[error("{0}: already holds a recording; name a new directory")]
    Occupied(PathBuf),
}

fn werr(path: &Path, e: impl Into<Box<dyn std::error::Error + Send + Sync>>) -> WriteError {
    WriteError::Io {
        path: path.to_path_buf(),
        source: e.into(),
    }
}

pub struct RecordingWriter {
    layout: Layout,
    meta: RecordingMeta,
    entries: Vec<FrameEntry>,
    /// `frames.csv`, one line appended per pair, so a recording cut short
    /// (power loss, SIGKILL) still lists every pair written before.
    index: std::io::BufWriter<std::fs::File>,
}

impl RecordingWriter {
    /// Creates the directory tree and writes `recording.toml`.
    pub fn create(root: &Path, meta: RecordingMeta) -> Result<Self, WriteError> {
        let layout = Layout::new(root);
        for d in layout.dirs() {
            std::fs::create_dir_all(&d).map_err(|e| werr(&d, e))?;
        }
        write_meta(&layout, &meta)?;
        let csv = layout.frames_csv();
        let mut index =
            std::io::BufWriter::new(std::fs::File::create(&csv).map_err(|e| werr(&csv, e))?);
        index
            .write_all(recording::frames_csv_text(&[]).as_bytes())
            .and_then(|_| index.flush())
            .map_err(|e| werr(&csv, e))?;
        Ok(RecordingWriter {
            layout,
            meta,
            entries: Vec::new(),
            index,
        })
    }

    pub fn meta(&self) -> &RecordingMeta {
        &self.meta
    }

    /// Replaces `recording.toml` (a camera reconnected and reported anew).
    pub fn set_meta(&mut self, meta: RecordingMeta) -> Result<(), WriteError> {
        write_meta(&self.layout, &meta)?;
        self.meta = meta;
        Ok(())
    }

    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Writes one frame pair; the RGB image is stored in the recording's
    /// pixel format (mosaiced again for BayerRG8, as the camera sends it).
    pub fn write_pair(
        &mut self,
        entry: FrameEntry,
        rgb: &RgbImage,
        tof: &[Abcy],
    ) -> Result<(), WriteError> {
        let rgb_path = self.layout.rgb(entry.index);
        match self.meta.rgb.pixel_format {
            RgbPixelFormat::RGB8 => rgb.save(&rgb_path),
            RgbPixelFormat::BayerRG8 => {
                let raw: GrayImage = crate::bayer::mosaic_rg8(rgb);
                raw.save(&rgb_path)
            }
        }
        .map_err(|e| werr(&rgb_path, e))?;
        let tof_path = self.layout.tof(entry.index);
        recording::tof_to_image(self.meta.tof.camera.width, self.meta.tof.camera.height, tof)
            .save(&tof_path)
            .map_err(|e| werr(&tof_path, e))?;
        let csv = self.layout.frames_csv();
        let line = recording::frames_csv_text(&[entry]);
        // Only the data line: the header went in at `create`.
        let line = line
            .lines()
            .nth(1)
            .map(|l| format!("{l}\n"))
            .unwrap_or_default();
        self.index
            .write_all(line.as_bytes())
            .and_then(|_| self.index.flush())
            .map_err(|e| werr(&csv, e))?;
        self.entries.push(entry);
        Ok(())
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Writes `truth/NNNNNN.toml` (instances, floor, board pose).
    pub fn write_truth_toml(&self, index: u64, truth: &TruthFrame) -> Result<(), WriteError> {
        let p = self.layout.truth_instances(index);
        let text = toml::to_string(truth).map_err(|e| werr(&p, e))?;
        std::fs::write(&p, text).map_err(|e| werr(&p, e))
    }

    pub fn write_truth(
        &self,
        index: u64,
        labels: &ImageBuffer<Luma<u16>, Vec<u16>>,
        truth: &TruthFrame,
    ) -> Result<(), WriteError> {
        let p = self.layout.truth_labels(index);
        labels.save(&p).map_err(|e| werr(&p, e))?;
        self.write_truth_toml(index, truth)
    }

    pub fn write_truth_calibration(&self, cal: &Calibration) -> Result<(), WriteError> {
        let p = self.layout.truth_calibration();
        std::fs::write(&p, calibration_toml(cal)).map_err(|e| werr(&p, e))
    }

    /// Writes `frames.csv` whole (the same lines the pairs appended).
    pub fn finish(self) -> Result<Layout, WriteError> {
        drop(self.index);
        let p = self.layout.frames_csv();
        std::fs::write(&p, recording::frames_csv_text(&self.entries)).map_err(|e| werr(&p, e))?;
        Ok(self.layout)
    }
}

/// Records frame pairs as they come (live `record`, `publish.recording`):
/// the recording is created with the first pair's metadata, its
/// `recording.toml` rewritten when a camera reconnects and reports anew,
/// and indices count from 0 in the order written.
pub struct PairRecorder {
    dir: PathBuf,
    writer: Option<RecordingWriter>,
}

impl PairRecorder {
    /// Refuses a directory that already holds a recording: recording over
    /// one would mix two runs.
    pub fn new(dir: &Path) -> Result<Self, WriteError> {
        if Layout::new(dir).meta().exists() {
            return Err(WriteError::Occupied(dir.to_path_buf()));
        }
        Ok(PairRecorder {
            dir: dir.to_path_buf(),
            writer: None,
        })
    }

    pub fn len(&self) -> usize {
        self.writer.as_ref().map_or(0, RecordingWriter::len)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn write(&mut self, pair: &crate::frame::FramePair) -> Result<(), WriteError> {
        let writer = match &mut self.writer {
            Some(w) => {
                if w.meta() != &*pair.meta {
                    w.set_meta((*pair.meta).clone())?;
                }
                w
            }
            None => self
                .writer
                .insert(RecordingWriter::create(&self.dir, (*pair.meta).clone())?),
        };
        let entry = FrameEntry {
            index: writer.len() as u64,
            rgb_ts_ns: pair.rgb.ts_ns,
            tof_ts_ns: pair.tof.ts_ns,
        };
        writer.write_pair(entry, &pair.rgb.image, &pair.tof.raw)
    }

    /// The recording's layout, or `None` when nothing was written.
    pub fn finish(self) -> Result<Option<Layout>, WriteError> {
        self.writer.map(RecordingWriter::finish).transpose()
    }
}
