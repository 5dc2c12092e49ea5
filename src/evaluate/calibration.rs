//! How far an estimated calibration is from the true rig, in the units a
//! technician cares about: degrees, millimetres, pixels of misalignment of
//! the ToF cloud on the RGB image at working distances.

use crate::calib::Calibration;
use nalgebra::{Point2, Point3};
use serde::Serialize;

/// Distances (metres) at which the overlay misalignment is measured.
pub const CHECK_DISTANCES_M: [f64; 3] = [3.0, 4.5, 6.0];

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CalibrationScore {
    pub rotation_err_deg: f64,
    pub translation_err_mm: f64,
    pub fx_rel_err: f64,
    pub fy_rel_err: f64,
    pub principal_point_err_px: f64,
    /// RMS pixel distance between ToF points projected with the estimate and
    /// with the truth, per distance in `CHECK_DISTANCES_M`.
    pub misalignment_rms_px: Vec<(f64, f64)>,
}

/// ToF points on a 32x24 grid of the Helios2's 69x51 degree view at
/// distance `z` along its optical axis.
fn tof_grid(z: f64) -> Vec<Point3<f64>> {
    let (tx, ty) = (34.5f64.to_radians().tan(), 25.5f64.to_radians().tan());
    let mut pts = Vec::new();
    for j in 0..24 {
        for i in 0..32 {
            let u = (i as f64 + 0.5) / 32.0 * 2.0 - 1.0;
            let v = (j as f64 + 0.5) / 24.0 * 2.0 - 1.0;
            pts.push(Point3::new(u * tx * z, v * ty * z, z));
        }
    }
    pts
}

pub fn score_calibration(
    truth: &Calibration,
    est: &Calibration,
    image: (u32, u32),
) -> CalibrationScore {
    let dr = truth.tof_to_rgb.rotation.inverse() * est.tof_to_rgb.rotation;
    let dt =
        (est.tof_to_rgb.translation.vector - truth.tof_to_rgb.translation.vector).norm() * 1000.0;
    let (kt, ke) = (truth.rgb.k, est.rgb.k);
    let pp = (Point2::new(ke[(0, 2)], ke[(1, 2)]) - Point2::new(kt[(0, 2)], kt[(1, 2)])).norm();
    let misalignment = CHECK_DISTANCES_M
        .iter()
        .map(|&z| {
            let (mut s, mut n) = (0.0, 0usize);
            for p in tof_grid(z) {
                let (Some(a), Some(b)) = (
                    truth.rgb.project(&truth.to_rgb(&p)),
                    est.rgb.project(&est.to_rgb(&p)),
                ) else {
                    continue;
                };
                if a.x < 0.0 || a.y < 0.0 || a.x >= image.0 as f64 || a.y >= image.1 as f64 {
                    continue;
                }
                s += (a - b).norm_squared();
                n += 1;
            }
            (
                z,
                if n > 0 {
                    (s / n as f64).sqrt()
                } else {
                    f64::NAN
                },
            )
        })
        .collect();
    CalibrationScore {
        rotation_err_deg: dr.angle().to_degrees(),
        translation_err_mm: dt,
        fx_rel_err: (ke[(0, 0)] - kt[(0, 0)]).abs() / kt[(0, 0)],
        fy_rel_err: (ke[(1, 1)] - kt[(1, 1)]).abs() / kt[(1, 1)],
        principal_point_err_px: pp,
        misalignment_rms_px: misalignment,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Rotation3, Vector3};

    fn cal(f: f64, angle_deg: f64, ty: f64) -> Calibration {
        let k = Matrix3::new(f, 0.0, 1024.0, 0.0, f, 768.0, 0.0, 0.0, 1.0);
        Calibration::new(
            k,
            [-0.1, 0.03, 0.0, 0.0, 0.0],
            Rotation3::from_euler_angles(0.0, angle_deg.to_radians(), 0.0),
            Vector3::new(0.0, ty, 0.0),
        )
    }

    #[test]
    fn truth_against_itself_is_perfect() {
        let t = cal(1740.0, 0.5, 0.065);
        let s = score_calibration(&t, &t, (2048, 1536));
        assert!(
            s.rotation_err_deg < 1e-9
                && s.translation_err_mm < 1e-9
                && s.principal_point_err_px == 0.0
        );
        assert!(s.misalignment_rms_px.iter().all(|(_, e)| *e < 1e-9));
    }

    #[test]
    fn errors_are_measured_in_the_right_units() {
        let s = score_calibration(
            &cal(1740.0, 0.5, 0.065),
            &cal(1741.74, 0.6, 0.067),
            (2048, 1536),
        );
        assert!((s.rotation_err_deg - 0.1).abs() < 1e-6, "{s:?}");
        assert!((s.translation_err_mm - 2.0).abs() < 1e-6);
        assert!((s.fx_rel_err - 0.001).abs() < 1e-9);
        // 0.1 degree at f = 1740 is about 3 px; the shift shrinks with distance.
        let m = &s.misalignment_rms_px;
        assert!(m[0].1 > 2.0 && m[0].1 < 5.0 && m[2].1 < m[0].1, "{m:?}");
    }

    /// A pinhole rig (no distortion) whose estimate differs in one known
    /// way, so that each figure can be worked out by hand.
    fn pinhole(cx: f64, cy: f64, tx: f64) -> Calibration {
        let k = Matrix3::new(1740.0, 0.0, cx, 0.0, 1740.0, cy, 0.0, 0.0, 1.0);
        Calibration::new(
            k,
            [0.0; 5],
            Rotation3::identity(),
            Vector3::new(tx, 0.0, 0.0),
        )
    }

    #[test]
    fn a_known_offset_scores_its_hand_computed_figures() {
        // The ToF camera 10 mm further right than the truth says: every
        // point shifts by f * 0.01 / z pixels, 5.8 px at 3 m, 3.867 at 4.5 m,
        // 2.9 at 6 m; no rotation, no intrinsics error.
        let s = score_calibration(
            &pinhole(1024.0, 768.0, 0.0),
            &pinhole(1024.0, 768.0, 0.01),
            (2048, 1536),
        );
        assert!(s.rotation_err_deg.abs() < 1e-9 && (s.translation_err_mm - 10.0).abs() < 1e-9);
        for (z, px) in &s.misalignment_rms_px {
            assert!((px - 17.4 / z).abs() < 1e-6, "{px} px at {z} m");
        }
        // The principal point 3 px right and 4 px down: 5 px off, and every
        // point shifts by those 5 px at every distance.
        let s = score_calibration(
            &pinhole(1024.0, 768.0, 0.0),
            &pinhole(1027.0, 772.0, 0.0),
            (2048, 1536),
        );
        assert!((s.principal_point_err_px - 5.0).abs() < 1e-12);
        assert!(s.translation_err_mm.abs() < 1e-12 && s.fx_rel_err == 0.0);
        for (z, px) in &s.misalignment_rms_px {
            assert!((px - 5.0).abs() < 1e-6, "{px} px at {z} m");
        }
    }
}
