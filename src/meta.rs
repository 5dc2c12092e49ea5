//! The two cameras as a recording or a live source describes them (the
//! `[rgb]`, `[tof]` and `[board]` tables of `recording.toml`): model, size,
//! pixel format, the ToF scale and factory lens, and what each camera was
//! set to. A leaf: the frames carry it, the recording reads and writes it,
//! and neither is needed to name it.

use serde::{Deserialize, Serialize};

/// How the Helios2 maps raw counts to millimetres, per coordinate A, B, C.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TofScale {
    pub scale_mm: [f32; 3],
    pub offset_mm: [f32; 3],
    /// A C count equal to this marks a pixel without depth.
    pub invalid_raw: u16,
}

impl Default for TofScale {
    /// The Helios2's factory values, as the recording format documents them.
    fn default() -> Self {
        TofScale {
            scale_mm: [0.25, 0.25, 0.25],
            offset_mm: [-8192.0, -8192.0, 0.0],
            invalid_raw: 65535,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RecordingMeta {
    pub format: String,
    #[serde(default)]
    pub description: String,
    pub rgb: RgbMeta,
    pub tof: TofMeta,
    pub board: Option<BoardMeta>,
}

/// Which camera it is and the size of its image: what the two cameras'
/// tables share.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct CameraId {
    #[serde(default)]
    pub model: String,
    #[serde(default)]
    pub serial: String,
    pub width: u32,
    pub height: u32,
}

impl CameraId {
    pub fn new(
        model: impl Into<String>,
        serial: impl Into<String>,
        (width, height): (u32, u32),
    ) -> Self {
        CameraId {
            model: model.into(),
            serial: serial.into(),
            width,
            height,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RgbMeta {
    #[serde(flatten)]
    pub camera: CameraId,
    pub pixel_format: RgbPixelFormat,
    #[serde(flatten)]
    pub settings: CameraSettings,
}

/// oresight's extension: what a camera was set to when it was recorded
/// (`record` writes them; replay does not need them to decode a frame).
/// A field not set is absent from the file: TOML has no null, so the
/// writer leaves `None` out, and a missing `Option` reads as `None`.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct CameraSettings {
    pub offset_x: Option<u32>,
    pub offset_y: Option<u32>,
    pub exposure_us: Option<f64>,
    pub gain_db: Option<f64>,
    pub frame_rate_hz: Option<f64>,
    pub packet_size: Option<u32>,
    /// How frames were paired: "camera" (the cameras' clocks, PTP) or "host" (arrival).
    pub timestamps: Option<String>,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub enum RgbPixelFormat {
    RGB8,
    BayerRG8,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct TofMeta {
    #[serde(flatten)]
    pub camera: CameraId,
    pub pixel_format: String,
    #[serde(deserialize_with = "crate::serde_exact::array")]
    pub scale_mm: [f32; 3],
    #[serde(deserialize_with = "crate::serde_exact::array")]
    pub offset_mm: [f32; 3],
    pub invalid_raw: u16,
    /// oresight's extension: the Helios2's factory intrinsics
    /// (`CalibFocalLengthX/Y`, `CalibOpticalCenterX/Y`), when recorded.
    pub calib_focal_length_px: Option<[f64; 2]>,
    pub calib_optical_center_px: Option<[f64; 2]>,
    /// oresight's extension: the Helios2's lens distortion
    /// (`CalibLensDistortionValue` 0..4: k1, k2, p1, p2, k3), when recorded.
    pub calib_lens_distortion: Option<[f64; 5]>,
    /// oresight's extension: `Scan3dOperatingMode` when recorded.
    pub operating_mode: Option<String>,
    #[serde(flatten)]
    pub settings: CameraSettings,
}

impl TofMeta {
    pub fn scale(&self) -> TofScale {
        TofScale {
            scale_mm: self.scale_mm,
            offset_mm: self.offset_mm,
            invalid_raw: self.invalid_raw,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct BoardMeta {
    pub kind: String,
    pub cols: u32,
    pub rows: u32,
    pub spacing_mm: f64,
    pub diameter_mm: f64,
    pub dark_on_light: bool,
}
