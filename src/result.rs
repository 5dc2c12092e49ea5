//! The result object every publisher sends (`ore-result/1`), one per frame
//! pair. Field names and units follow the result-stream contract exactly;
//! oresight's additions (`warnings`, `no_depth`, `crack_normal`,
//! `passes_grizzly`) are optional fields, which the contract allows.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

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
    /// Patches of floor where the ToF camera returned nothing (a dark or
    /// wet rock may be there, unmeasured); absent when there are none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub no_depth: Vec<NoDepthResult>,
}

/// A patch the ToF camera returned no depth from, as it lies on the floor
/// plane (`cloud::no_depth`): nothing there can be measured or struck.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct NoDepthResult {
    /// Full-resolution RGB pixels it covers.
    pub area_px: u64,
    /// `[x0, y0, x1, y1]`, inclusive-exclusive, full-resolution RGB pixels.
    pub bbox_px: [u32; 4],
    /// Its centre in the RGB image.
    pub centroid_px: [f64; 2],
    /// Its centre on the floor plane, RGB camera frame.
    pub centroid_m: [f64; 3],
    /// Along the floor: longest, then across.
    pub size_m: [f64; 2],
    /// Its area on the floor plane.
    pub area_m2: f64,
}

impl FrameResult {
    /// The result of a frame in which nothing was found (no floor either).
    pub fn empty(frame: u64, rgb_ts_ns: u64, tof_ts_ns: u64) -> FrameResult {
        FrameResult {
            schema: SCHEMA.into(),
            build: String::new(),
            frame,
            rgb_ts_ns,
            tof_ts_ns,
            latency_ms: 0.0,
            floor: None,
            regions: Vec::new(),
            warnings: Vec::new(),
            no_depth: Vec::new(),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ResultsError {
    #[error("cannot read results {path}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: line {line} is not an {SCHEMA} object")]
    Parse {
        path: PathBuf,
        line: usize,
        source: serde_json::Error,
    },
    #[error("{path}: line {line}: schema {schema:?}; this oresight scores {SCHEMA:?}")]
    Schema {
        path: PathBuf,
        line: usize,
        schema: String,
    },
}

/// The results of a run as written to a results file (JSON Lines, one
/// object per frame; blank lines skipped), each checked for its schema.
pub fn read_jsonl(path: &Path) -> Result<Vec<FrameResult>, ResultsError> {
    let text = std::fs::read_to_string(path).map_err(|source| ResultsError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut out = Vec::new();
    for (n, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let r: FrameResult = serde_json::from_str(line).map_err(|source| ResultsError::Parse {
            path: path.to_path_buf(),
            line: n + 1,
            source,
        })?;
        if r.schema != SCHEMA {
            return Err(ResultsError::Schema {
                path: path.to_path_buf(),
                line: n + 1,
                schema: r.schema,
            });
        }
        out.push(r);
    }
    Ok(out)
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
    /// Tops standing apart in the rock's height map (`classify::regions`);
    /// absent off the regions path or where too few of its cells have depth.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tops: Option<u32>,
    pub confidence: f64,
    /// Unit surface normal at the crack point (towards the cameras).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crack_normal: Option<[f64; 3]>,
    /// Whether the rock's smallest cross-section passes the grizzly aperture
    /// (present when `classify.grizzly_aperture_m` is configured).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub passes_grizzly: Option<bool>,
}
