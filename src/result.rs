//! The result object every publisher sends (`ore-result/1`), one per frame
//! pair. Field names and units follow the result-stream contract exactly;
//! oresight's additions (`warnings`, `crack_normal`, `passes_grizzly`) are
//! optional fields, which the contract allows.

use serde::{Deserialize, Serialize};

pub const SCHEMA: &str = "ore-result/1";

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct FrameResult {
    pub schema: String,
    /// The build that made it (`build_info::BUILD`), an addition to the
    /// spec's fields: a result can be traced to its binary.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub build: String,
    pub frame: u64,
    pub rgb_ts_ns: u64,
    pub tof_ts_ns: u64,
    /// From the later frame's arrival at the daemon to publication.
    pub latency_ms: f64,
    /// The fitted winze floor; `null` when no plane could be fitted.
    pub floor: Option<FloorResult>,
    pub regions: Vec<RegionResult>,
    /// What went wrong with this frame without stopping it (no valid ToF
    /// points, calibration maps nothing into the image, ...).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct FloorResult {
    /// Unit normal in the RGB frame, pointing towards the cameras.
    pub normal: [f64; 3],
    /// Distance of the RGB camera from the plane: height(X) = normal . X + d_m.
    pub d_m: f64,
    /// RMS distance of the floor inliers from the plane.
    pub rms_m: f64,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum RockClass {
    Ore,
    Pile,
}

impl RockClass {
    pub fn name(self) -> &'static str {
        match self {
            RockClass::Ore => "ore",
            RockClass::Pile => "pile",
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RegionResult {
    /// The value of this region's pixels in the frame's label image.
    pub id: u32,
    pub class: RockClass,
    pub area_px: u64,
    /// `[x0, y0, x1, y1]`, inclusive-exclusive, full-resolution RGB pixels.
    pub bbox_px: [u32; 4],
    pub centroid_px: [f64; 2],
    /// ToF points in the region's fragment.
    pub points: u32,
    pub height_m: f64,
    pub centroid_m: [f64; 3],
    /// Oriented extent: longest and middle along the floor, then height.
    pub size_m: [f64; 3],
    pub volume_m3: f64,
    pub crack_point_m: [f64; 3],
    /// Share of edge pixels in short chains; `null` until the edge stage runs.
    pub edge_short_ratio: Option<f64>,
    /// Piece-scale relief of the rock's surface over the floor's in the
    /// same frame (`classify::relief`); absent when too few ToF points.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relief_ratio: Option<f64>,
    pub confidence: f64,
    /// Unit surface normal at the crack point (towards the cameras).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crack_normal: Option<[f64; 3]>,
    /// Whether the rock's smallest cross-section passes the grizzly aperture
    /// (present when `classify.grizzly_aperture_m` is configured).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub passes_grizzly: Option<bool>,
}
