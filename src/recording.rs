//! The on-disk recording format (`ore-recording/1`): metadata, frame index
//! and the PNG encodings of RGB, ToF and truth images.
//!
//! Both directions live here so the reader (`source::replay`) and the writer
//! (`record`, the simulator) cannot drift apart. Readers accept unknown fields;
//! see `docs/formats.md` for the contract in full.

use crate::frame::Abcy;
pub use crate::meta::{
    BoardMeta, CameraId, CameraSettings, RecordingMeta, RgbMeta, RgbPixelFormat, TofMeta,
};
use image::{ImageBuffer, Luma, Rgba};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const FORMAT: &str = "ore-recording/1";

#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("{path}: cannot read")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {msg}")]
    Invalid { path: PathBuf, msg: String },
    #[error("{path}: not a valid PNG")]
    Png {
        path: PathBuf,
        source: image::ImageError,
    },
}

impl RecordingError {
    pub fn invalid(path: &Path, msg: impl Into<String>) -> Self {
        RecordingError::Invalid {
            path: path.to_path_buf(),
            msg: msg.into(),
        }
    }
}

/// One line of `frames.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameEntry {
    pub index: u64,
    pub rgb_ts_ns: u64,
    pub tof_ts_ns: u64,
}

/// Ground truth of one instance, `truth/NNNNNN.toml`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct TruthInstance {
    pub id: u32,
    pub class: String,
    pub height_m: f64,
    pub volume_m3: f64,
    pub centroid_m: [f64; 3],
}

/// oresight's addition to `truth/NNNNNN.toml`: the true floor plane in the
/// RGB frame, height(X) = normal . X + d_m.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct TruthFloor {
    pub normal: [f64; 3],
    pub d_m: f64,
}

/// oresight's addition for calibration recordings: the true board pose,
/// board frame (OpenCV object points, mm) to RGB frame: X = R * P + t.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct TruthBoardPose {
    #[serde(rename = "R")]
    pub r: [[f64; 3]; 3],
    pub t_mm: [f64; 3],
}

#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct TruthFrame {
    #[serde(default, rename = "instance", skip_serializing_if = "Vec::is_empty")]
    pub instances: Vec<TruthInstance>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub floor: Option<TruthFloor>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub board_pose: Option<TruthBoardPose>,
}

/// The file name of frame `index` with extension `ext`, `NNNNNN.ext`: the
/// one spelling for a recording's frames and for the label, edge and
/// overlay directories written beside them (specs: `DIR/NNNNNN.png`).
pub fn frame_file(index: u64, ext: &str) -> String {
    format!("{index:06}.{ext}")
}

/// Paths inside a recording directory.
#[derive(Clone, Debug)]
pub struct Layout {
    pub root: PathBuf,
}

impl Layout {
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Layout { root: root.into() }
    }
    /// The directories a recording's frames and truth go in.
    pub fn dirs(&self) -> [PathBuf; 3] {
        ["rgb", "tof", "truth"].map(|d| self.root.join(d))
    }
    pub fn meta(&self) -> PathBuf {
        self.root.join("recording.toml")
    }
    pub fn frames_csv(&self) -> PathBuf {
        self.root.join("frames.csv")
    }
    pub fn rgb(&self, index: u64) -> PathBuf {
        self.root.join("rgb").join(frame_file(index, "png"))
    }
    pub fn tof(&self, index: u64) -> PathBuf {
        self.root.join("tof").join(frame_file(index, "png"))
    }
    pub fn truth_labels(&self, index: u64) -> PathBuf {
        self.root.join("truth").join(frame_file(index, "png"))
    }
    pub fn truth_instances(&self, index: u64) -> PathBuf {
        self.root.join("truth").join(frame_file(index, "toml"))
    }
    pub fn truth_calibration(&self) -> PathBuf {
        self.root.join("truth").join("calibration.toml")
    }
}

fn read_text(path: &Path) -> Result<String, RecordingError> {
    let max = if path.extension().is_some_and(|e| e == "csv") {
        crate::textfile::MAX_CSV_BYTES
    } else {
        crate::textfile::MAX_TOML_BYTES
    };
    crate::textfile::read_bounded(path, max).map_err(|source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    })
}

pub fn read_meta(layout: &Layout) -> Result<RecordingMeta, RecordingError> {
    let path = layout.meta();
    let meta: RecordingMeta = toml::from_str(&read_text(&path)?)
        .map_err(|e| RecordingError::invalid(&path, e.to_string()))?;
    if meta.format != FORMAT {
        return Err(RecordingError::invalid(
            &path,
            format!(
                "format is {:?}; this oresight reads {FORMAT:?}",
                meta.format
            ),
        ));
    }
    if meta.tof.pixel_format != "Coord3D_ABCY16" {
        return Err(RecordingError::invalid(
            &path,
            format!(
                "tof.pixel_format is {:?}; only \"Coord3D_ABCY16\" is supported",
                meta.tof.pixel_format
            ),
        ));
    }
    for (name, w, h) in [
        ("rgb", meta.rgb.camera.width, meta.rgb.camera.height),
        ("tof", meta.tof.camera.width, meta.tof.camera.height),
    ] {
        if w == 0 || h == 0 {
            return Err(RecordingError::invalid(
                &path,
                format!("{name}.width and {name}.height must be positive"),
            ));
        }
    }
    Ok(meta)
}

/// A pair listed twice would be processed twice and another never read (one
/// calibration view four times calibrated with a 266 mm error): refused.
/// Timestamps that run backwards, repeat, or set the two frames of a pair
/// far apart are worth a warning, not a refusal: recordings come from
/// cameras whose clocks can jump.
fn check_frame_entries(
    path: &Path,
    entries: Vec<FrameEntry>,
) -> Result<Vec<FrameEntry>, RecordingError> {
    let mut seen = std::collections::HashSet::new();
    for e in &entries {
        if !seen.insert(e.index) {
            return Err(RecordingError::invalid(
                path,
                format!("frame index {} is listed twice", e.index),
            ));
        }
    }
    /// Two frames of one pair further apart than this are not one moment.
    const PAIR_APART_NS: u64 = 100_000_000;
    for w in entries.windows(2) {
        let (a, b) = (w[0], w[1]);
        if b.rgb_ts_ns <= a.rgb_ts_ns || b.tof_ts_ns <= a.tof_ts_ns {
            tracing::warn!(
                "{}: frame {} is not stamped after frame {}",
                path.display(),
                b.index,
                a.index
            );
        }
    }
    if let Some(e) = entries
        .iter()
        .find(|e| e.rgb_ts_ns.abs_diff(e.tof_ts_ns) > PAIR_APART_NS)
    {
        tracing::warn!(
            "{}: frame {}'s RGB and ToF stamps are {:.0} ms apart",
            path.display(),
            e.index,
            e.rgb_ts_ns.abs_diff(e.tof_ts_ns) as f64 / 1e6
        );
    }
    Ok(entries)
}

pub fn parse_frames_csv(path: &Path, text: &str) -> Result<Vec<FrameEntry>, RecordingError> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    match lines.next() {
        Some((_, header)) if header.trim() == "index,rgb_ts_ns,tof_ts_ns" => {}
        _ => {
            return Err(RecordingError::invalid(
                path,
                "the first line must be the header `index,rgb_ts_ns,tof_ts_ns`",
            ))
        }
    }
    lines
        .map(|(n, line)| {
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            let parse = |i: usize| -> Result<u64, RecordingError> {
                fields.get(i).and_then(|f| f.parse().ok()).ok_or_else(|| {
                    RecordingError::invalid(
                        path,
                        format!(
                            "line {}: expected three unsigned integers, got {line:?}",
                            n + 1
                        ),
                    )
                })
            };
            Ok(FrameEntry {
                index: parse(0)?,
                rgb_ts_ns: parse(1)?,
                tof_ts_ns: parse(2)?,
            })
        })
        .collect::<Result<Vec<_>, _>>()
        .and_then(|entries| check_frame_entries(path, entries))
}

pub fn read_frames_csv(layout: &Layout) -> Result<Vec<FrameEntry>, RecordingError> {
    let path = layout.frames_csv();
    parse_frames_csv(&path, &read_text(&path)?)
}

pub fn frames_csv_text(entries: &[FrameEntry]) -> String {
    let mut s = String::from("index,rgb_ts_ns,tof_ts_ns\n");
    for e in entries {
        s.push_str(&format!("{},{},{}\n", e.index, e.rgb_ts_ns, e.tof_ts_ns));
    }
    s
}

fn open_png(path: &Path) -> Result<image::DynamicImage, RecordingError> {
    let bytes = std::fs::read(path).map_err(|source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    image::load_from_memory_with_format(&bytes, image::ImageFormat::Png).map_err(|source| {
        RecordingError::Png {
            path: path.to_path_buf(),
            source,
        }
    })
}

fn check_size(
    path: &Path,
    what: &str,
    got: (u32, u32),
    want: (u32, u32),
) -> Result<(), RecordingError> {
    if got != want {
        return Err(RecordingError::invalid(
            path,
            format!(
                "{what} is {}x{}, recording.toml says {}x{}",
                got.0, got.1, want.0, want.1
            ),
        ));
    }
    Ok(())
}

/// Reads an RGB frame PNG in the given pixel format, demosaicing BayerRG8.
pub fn read_rgb_png(path: &Path, meta: &RgbMeta) -> Result<image::RgbImage, RecordingError> {
    let img = open_png(path)?;
    let want = (meta.camera.width, meta.camera.height);
    match (meta.pixel_format, img) {
        (RgbPixelFormat::RGB8, image::DynamicImage::ImageRgb8(rgb)) => {
            check_size(path, "RGB image", rgb.dimensions(), want)?;
            Ok(rgb)
        }
        (RgbPixelFormat::BayerRG8, image::DynamicImage::ImageLuma8(raw)) => {
            check_size(path, "Bayer mosaic", raw.dimensions(), want)?;
            Ok(crate::bayer::demosaic_rg8(&raw))
        }
        (fmt, other) => Err(RecordingError::invalid(
            path,
            format!(
                "pixel_format {fmt:?} needs an 8-bit {} PNG, this one is {:?}",
                if fmt == RgbPixelFormat::RGB8 {
                    "3-channel"
                } else {
                    "1-channel"
                },
                other.color()
            ),
        )),
    }
}

/// Reads a BayerRG8 frame PNG as the mosaic the camera sent (no demosaicing).
pub fn read_bayer_png(path: &Path, meta: &RgbMeta) -> Result<image::GrayImage, RecordingError> {
    match open_png(path)? {
        image::DynamicImage::ImageLuma8(raw) => {
            check_size(
                path,
                "Bayer mosaic",
                raw.dimensions(),
                (meta.camera.width, meta.camera.height),
            )?;
            Ok(raw)
        }
        other => Err(RecordingError::invalid(
            path,
            format!(
                "a BayerRG8 frame must be an 8-bit 1-channel PNG, this one is {:?}",
                other.color()
            ),
        )),
    }
}

/// Reads a ToF frame PNG (16-bit, 4 channels: A, B, C, Y).
pub fn read_tof_png(path: &Path, meta: &TofMeta) -> Result<Vec<Abcy>, RecordingError> {
    match open_png(path)? {
        image::DynamicImage::ImageRgba16(img) => {
            check_size(
                path,
                "ToF frame",
                img.dimensions(),
                (meta.camera.width, meta.camera.height),
            )?;
            Ok(img.pixels().map(|p| p.0).collect())
        }
        other => Err(RecordingError::invalid(
            path,
            format!(
                "a ToF frame must be a 16-bit 4-channel PNG (A, B, C, Y), this one is {:?}",
                other.color()
            ),
        )),
    }
}

/// Reads a 16-bit 1-channel label PNG (truth or oresight's own labels).
pub fn read_label_png(path: &Path) -> Result<ImageBuffer<Luma<u16>, Vec<u16>>, RecordingError> {
    match open_png(path)? {
        image::DynamicImage::ImageLuma16(img) => Ok(img),
        other => Err(RecordingError::invalid(
            path,
            format!(
                "a label image must be a 16-bit 1-channel PNG, this one is {:?}",
                other.color()
            ),
        )),
    }
}

pub fn tof_to_image(width: u32, height: u32, raw: &[Abcy]) -> ImageBuffer<Rgba<u16>, Vec<u16>> {
    let flat: Vec<u16> = raw.iter().flat_map(|p| p.iter().copied()).collect();
    ImageBuffer::from_raw(width, height, flat).expect("raw has width*height pixels")
}

pub fn read_truth(layout: &Layout, index: u64) -> Result<TruthFrame, RecordingError> {
    let path = layout.truth_instances(index);
    toml::from_str(&read_text(&path)?).map_err(|e| RecordingError::invalid(&path, e.to_string()))
}
