//! What a calibration says of itself: the provenance written into the
//! calibration file (how well it fits, from what, by which build, how
//! sure), the RGB-only intrinsics file, and the summaries `oresight
//! calibrate --json` writes for scripts.

use super::board::BoardSpec;
use super::file::{rows, Provenance, Sigmas};
use super::rig::{RigCalibration, ViewDetection};
use super::zhang::{IntrinsicSigmas, IntrinsicsEstimate};
use crate::meta::RecordingMeta;
use serde::Serialize;

impl Provenance {
    /// The provenance of `rig`, calibrated from a recording described by
    /// `meta` with `board`, made at `created` (UTC, RFC 3339).
    pub fn of(
        rig: &RigCalibration,
        meta: &RecordingMeta,
        board: &BoardSpec,
        created: String,
    ) -> Self {
        Provenance {
            rms_px: rig.intrinsics.rms_px,
            rig_rms_px: rig.pnp.rms_px,
            views_used: rig.intrinsics.poses.iter().filter(|p| p.is_some()).count(),
            points_used: rig.intrinsics.points_used,
            rig_points_used: rig.pnp.inliers.iter().filter(|i| **i).count(),
            created,
            build: crate::build_info::BUILD.into(),
            rgb_serial: meta.rgb.camera.serial.clone(),
            tof_serial: meta.tof.camera.serial.clone(),
            board: board.to_string(),
            sigma: Sigmas {
                fx: rig.bundle.sigma_k[0],
                fy: rig.bundle.sigma_k[1],
                cx: rig.bundle.sigma_k[2],
                cy: rig.bundle.sigma_k[3],
                dist: rig.bundle.sigma_dist,
                rotation_deg: rig.pnp.sigma_rotation_deg,
                translation_mm: rig.pnp.sigma_translation_mm,
            },
        }
    }
}

/// `oresight calibrate --json`: the fit, the views it used, the ToF lens,
/// the warnings and the time taken.
#[derive(Clone, Debug, Serialize)]
pub struct RigSummary {
    pub build: String,
    pub rms_px: f64,
    pub rig_rms_px: f64,
    /// Views read, views with the board found in the RGB and in the ToF image.
    pub views: usize,
    pub views_rgb: usize,
    pub views_tof: usize,
    pub pairs_used: usize,
    pub sigma: SummarySigmas,
    pub tof_lens: Option<LensSummary>,
    pub warnings: Vec<String>,
    pub detection_s_per_view: f64,
    pub total_s: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct SummarySigmas {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub rotation_deg: f64,
    pub translation_mm: f64,
}

/// The ToF lens fitted to the clouds, and how far the factory lens is from it.
#[derive(Clone, Debug, Serialize)]
pub struct LensSummary {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub dist: [f64; 5],
    pub fit_rms_px: f64,
    pub worst_view_rms_px: f64,
    pub correction_px: f64,
    pub factory_rms_px: Option<f64>,
    pub factory_max_px: Option<f64>,
}

impl RigSummary {
    /// The summary of `rig`, solved from `views`, with the detection time
    /// per view and the whole run's, seconds.
    pub fn of(rig: &RigCalibration, views: &[ViewDetection], detect_s: f64, total_s: f64) -> Self {
        let b = &rig.bundle;
        RigSummary {
            build: crate::build_info::BUILD.into(),
            rms_px: rig.intrinsics.rms_px,
            rig_rms_px: rig.pnp.rms_px,
            views: views.len(),
            views_rgb: views.iter().filter(|v| v.rgb.is_ok()).count(),
            views_tof: views.iter().filter(|v| v.tof.is_ok()).count(),
            pairs_used: rig.pairs_used,
            sigma: SummarySigmas {
                fx: b.sigma_k[0],
                fy: b.sigma_k[1],
                cx: b.sigma_k[2],
                cy: b.sigma_k[3],
                rotation_deg: rig.pnp.sigma_rotation_deg,
                translation_mm: rig.pnp.sigma_translation_mm,
            },
            tof_lens: rig.tof_lens.as_ref().map(|l| {
                let k = l.rays.lens.k;
                LensSummary {
                    fx: k[(0, 0)],
                    fy: k[(1, 1)],
                    cx: k[(0, 2)],
                    cy: k[(1, 2)],
                    dist: l.rays.lens.dist.to_array(),
                    fit_rms_px: l.rays.rms_px,
                    worst_view_rms_px: l.worst_rms_px,
                    correction_px: l.rays.correction_px(),
                    factory_rms_px: l.factory_px.map(|f| f.0),
                    factory_max_px: l.factory_px.map(|f| f.1),
                }
            }),
            warnings: rig.warnings.clone(),
            detection_s_per_view: detect_s,
            total_s,
        }
    }
}

/// One standard deviation of each intrinsic.
#[derive(Clone, Debug, Serialize)]
pub struct IntrinsicSigmaSummary {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub dist: [f64; 5],
}

impl From<&IntrinsicSigmas> for IntrinsicSigmaSummary {
    fn from(s: &IntrinsicSigmas) -> Self {
        IntrinsicSigmaSummary {
            fx: s.fx,
            fy: s.fy,
            cx: s.cx,
            cy: s.cy,
            dist: s.dist,
        }
    }
}

/// `oresight calibrate --rgb-only --out`: the RGB camera's intrinsics
/// alone, with how well they fit and from what.
#[derive(Clone, Debug, Serialize)]
pub struct IntrinsicsFile {
    #[serde(rename = "K")]
    pub k: [[f64; 3]; 3],
    pub dist: [f64; 5],
    pub image_size: [u32; 2],
    pub rms_px: f64,
    pub views_used: usize,
    pub points_used: usize,
    pub board: String,
    /// UTC, RFC 3339.
    pub created: String,
    pub sigma: IntrinsicSigmaSummary,
}

impl IntrinsicsFile {
    pub fn of(
        est: &IntrinsicsEstimate,
        (w, h): (u32, u32),
        views_used: usize,
        board: &BoardSpec,
        created: String,
    ) -> Self {
        IntrinsicsFile {
            k: rows(&est.intrinsics.k),
            dist: est.intrinsics.dist.to_array(),
            image_size: [w, h],
            rms_px: est.rms_px,
            views_used,
            points_used: est.points_used,
            board: board.to_string(),
            created,
            sigma: (&est.sigma).into(),
        }
    }
}

/// `oresight calibrate --rgb-only --json`.
#[derive(Clone, Debug, Serialize)]
pub struct IntrinsicsSummary {
    pub build: String,
    pub image_size: [u32; 2],
    pub views_found: usize,
    pub views: usize,
    #[serde(rename = "K")]
    pub k: [[f64; 3]; 3],
    pub dist: [f64; 5],
    pub rms_px: f64,
    pub view_rms_px: Vec<Option<f64>>,
    pub sigma: IntrinsicSigmaSummary,
    pub warnings: Vec<String>,
    pub detection_s: f64,
    pub total_s: f64,
}

impl IntrinsicsSummary {
    /// `est` from `views` images, `found` of them with the board; seconds
    /// for the detection and the whole run.
    pub fn of(
        est: &IntrinsicsEstimate,
        (w, h): (u32, u32),
        (found, views): (usize, usize),
        (detection_s, total_s): (f64, f64),
    ) -> Self {
        IntrinsicsSummary {
            build: crate::build_info::BUILD.into(),
            image_size: [w, h],
            views_found: found,
            views,
            k: rows(&est.intrinsics.k),
            dist: est.intrinsics.dist.to_array(),
            rms_px: est.rms_px,
            view_rms_px: est.view_rms_px.clone(),
            sigma: (&est.sigma).into(),
            warnings: est.warnings.clone(),
            detection_s,
            total_s,
        }
    }
}
