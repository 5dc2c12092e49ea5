//! Writes recordings in the `ore-recording/1` format: frame pairs as the
//! cameras delivered them, plus truth when the writer knows it (simulator).
//! Live-camera `record` will use the same writer.

use crate::calib::{file::calibration_toml, Calibration};
use crate::frame::Abcy;
use crate::recording::{self, FrameEntry, Layout, RecordingMeta, RgbPixelFormat, TruthFrame};
use image::{GrayImage, ImageBuffer, Luma, RgbImage};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
#[error("{path}: cannot write: {msg}")]
pub struct WriteError {
    pub path: PathBuf,
    pub msg: String,
}

fn werr(path: &Path, e: impl std::fmt::Display) -> WriteError {
    WriteError {
        path: path.to_path_buf(),
        msg: e.to_string(),
    }
}

pub struct RecordingWriter {
    layout: Layout,
    meta: RecordingMeta,
    entries: Vec<FrameEntry>,
}

impl RecordingWriter {
    /// Creates the directory tree and writes `recording.toml`.
    pub fn create(root: &Path, meta: RecordingMeta) -> Result<Self, WriteError> {
        let layout = Layout::new(root);
        for sub in ["rgb", "tof", "truth"] {
            let d = root.join(sub);
            std::fs::create_dir_all(&d).map_err(|e| werr(&d, e))?;
        }
        let text = toml::to_string(&meta).map_err(|e| werr(&layout.meta(), e))?;
        std::fs::write(layout.meta(), text).map_err(|e| werr(&layout.meta(), e))?;
        Ok(RecordingWriter {
            layout,
            meta,
            entries: Vec::new(),
        })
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
                let raw: GrayImage = crate::source::bayer::mosaic_rg8(rgb);
                raw.save(&rgb_path)
            }
        }
        .map_err(|e| werr(&rgb_path, e))?;
        let tof_path = self.layout.tof(entry.index);
        recording::tof_to_image(self.meta.tof.width, self.meta.tof.height, tof)
            .save(&tof_path)
            .map_err(|e| werr(&tof_path, e))?;
        self.entries.push(entry);
        Ok(())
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

    /// Writes `frames.csv`; until then the recording is incomplete.
    pub fn finish(self) -> Result<Layout, WriteError> {
        let p = self.layout.frames_csv();
        std::fs::write(&p, recording::frames_csv_text(&self.entries)).map_err(|e| werr(&p, e))?;
        Ok(self.layout)
    }
}
