//! Projects ToF points into the full-resolution RGB image.
//!
//! The two cameras sit a few centimetres apart, so a ToF point can be hidden
//! from the RGB camera behind a nearer surface. A coarse z-buffer keeps, per
//! cell of `zbuffer_px` pixels, only points within `depth_tolerance_m` of the
//! nearest one; the rest are not assigned to any pixel.

use crate::calib::Intrinsics;
use nalgebra::{Point2, Point3};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProjectedPoint {
    /// Image coordinates in the RGB image (sub-pixel; OpenCV's convention,
    /// pixel centres on integers).
    pub px: Point2<f32>,
    /// The pixel it falls in: `px` rounded.
    pub pixel: [u32; 2],
    /// The point in the RGB camera frame, metres.
    pub p: Point3<f32>,
}

#[derive(Clone, Debug, Default)]
pub struct ProjectedCloud {
    pub width: u32,
    pub height: u32,
    /// Visible points, in ToF pixel order.
    pub points: Vec<ProjectedPoint>,
    /// Valid ToF points that fell outside the RGB image.
    pub outside: usize,
    /// Points inside the image but hidden behind a nearer surface.
    pub occluded: usize,
}

pub const ZBUFFER_PX: u32 = 4;
pub const DEPTH_TOLERANCE_M: f32 = 0.05;

/// Projects valid ToF points, already transformed into the RGB camera
/// frame (the caller needs them there for the floor fit too), through the
/// RGB intrinsics.
pub fn project_points(
    points_rgb: &[Point3<f64>],
    intr: &Intrinsics,
    width: u32,
    height: u32,
) -> ProjectedCloud {
    use rayon::prelude::*;
    // The lens model per point is the cost here: in parallel, order kept.
    let mut candidates: Vec<ProjectedPoint> = points_rgb
        .par_iter()
        .filter_map(|p| {
            let px = intr.project(p)?;
            let (u, v) = ((px.x + 0.5).floor(), (px.y + 0.5).floor());
            (u >= 0.0 && v >= 0.0 && u < width as f64 && v < height as f64).then(|| {
                ProjectedPoint {
                    px: px.cast::<f32>(),
                    pixel: [u as u32, v as u32],
                    p: p.cast::<f32>(),
                }
            })
        })
        .collect();
    let outside = points_rgb.len() - candidates.len();
    let gw = width.div_ceil(ZBUFFER_PX) as usize;
    let gh = height.div_ceil(ZBUFFER_PX) as usize;
    let cell = |q: &ProjectedPoint| {
        (q.pixel[1] as usize / ZBUFFER_PX as usize) * gw + q.pixel[0] as usize / ZBUFFER_PX as usize
    };
    let mut nearest = vec![f32::INFINITY; gw * gh];
    for q in &candidates {
        let c = cell(q);
        let r = q.p.coords.norm();
        if r < nearest[c] {
            nearest[c] = r;
        }
    }
    let before = candidates.len();
    candidates.retain(|q| q.p.coords.norm() <= nearest[cell(q)] + DEPTH_TOLERANCE_M);
    ProjectedCloud {
        width,
        height,
        occluded: before - candidates.len(),
        points: candidates,
        outside,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::Calibration;
    use nalgebra::{Matrix3, Rotation3, Vector3};

    /// Projects ToF-frame points through a rig with the ToF 65 mm below.
    fn project_tof(points_tof: &[Point3<f64>]) -> ProjectedCloud {
        let k = Matrix3::new(1000.0, 0.0, 500.0, 0.0, 1000.0, 400.0, 0.0, 0.0, 1.0);
        let rig = Calibration::new(
            k,
            [0.0; 5],
            Rotation3::identity(),
            Vector3::new(0.0, 0.065, 0.0),
        );
        let in_rgb: Vec<Point3<f64>> = points_tof.iter().map(|p| rig.to_rgb(p)).collect();
        project_points(&in_rgb, &rig.rgb, 1000, 800)
    }

    #[test]
    fn point_lands_on_expected_pixel() {
        // X_rgb = X_tof + (0, 0.065, 0): (0.2, -0.065, 4) -> (0.2, 0, 4) -> (550, 400).
        let pc = project_tof(&[Point3::new(0.2, -0.065, 4.0)]);
        assert_eq!(pc.points.len(), 1);
        assert!((pc.points[0].px - Point2::new(550.0, 400.0)).norm() < 1e-3);
    }

    #[test]
    fn hidden_point_is_not_assigned() {
        // Two points on the same RGB ray, 1 m apart: only the nearer is kept.
        let near = Point3::new(0.1, -0.065, 3.0);
        let far = Point3::new(0.1 * 4.0 / 3.0, -0.065, 4.0);
        let pc = project_tof(&[far, near]);
        assert_eq!(pc.points.len(), 1);
        assert_eq!(pc.occluded, 1);
        assert!((pc.points[0].p.z - 3.0).abs() < 1e-6);
    }

    #[test]
    fn calibration_mapping_nothing_gives_empty_cloud() {
        let pc = project_tof(&[Point3::new(0.0, 0.0, -4.0)]);
        assert!(pc.points.is_empty());
        assert_eq!(pc.outside, 1);
    }
}
