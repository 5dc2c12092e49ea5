//! 3D circle centres from the ToF camera.
//!
//! The dark circles return little light, so the depth under a circle is the
//! noisiest (or missing) on the board; the pixel under a centre is not used.
//! Instead: fit a plane to the board's light surface around the circles
//! (RANSAC, then least squares on the inliers), and intersect the ray
//! through each sub-pixel circle centre with it. The rays come from the
//! cloud itself (`rays`), lens distortion included.

use super::board::BoardSpec;
use super::grid::GridDetection;
use super::homography::homography;
use super::model::circle_centroid_bias;
use super::rays::TofRays;
use crate::frame::TofCloud;
use crate::plane::axes as plane_axes;
use crate::plane::{fit_floor, FloorParams, Plane};
use image::GrayImage;
use nalgebra::{Point2, Point3, Vector3};

#[derive(Clone, Debug, thiserror::Error, PartialEq)]
pub enum TofError {
    #[error("only {0} valid ToF points on the board around the circles; at least 30 are needed for its plane")]
    BoardTooSparse(usize),
    #[error("the board plane does not fit the ToF points ({0})")]
    NoPlane(String),
    #[error("the board plane does not fit the ToF points")]
    Plane(#[source] crate::plane::FloorError),
}

/// The Y channel as 8 bits, scaled so the brightest 0.5% saturate: the
/// board's white is then near the top of the range at any distance.
///
/// An isolated pixel without depth (a dropout among valid neighbours)
/// takes the median intensity of its valid neighbours: a camera may report
/// it dark, and a dark speck beside a three-pixel circle is indistinguishable
/// from a circle. Clusters of invalid pixels (the dark circles themselves
/// return little light) are left as they are.
pub fn intensity_image(cloud: &TofCloud) -> GrayImage {
    let (w, h) = (cloud.width as i64, cloud.height as i64);
    let mut filled = cloud.intensity.clone();
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            if cloud.points[i].is_some() {
                continue;
            }
            let near8 = crate::raster::neighbours8(i, w as usize, h as usize);
            let mut near: Vec<u16> = near8
                .filter(|&j| cloud.points[j].is_some())
                .map(|j| cloud.intensity[j])
                .collect();
            if near.len() >= 6 {
                near.sort_unstable();
                filled[i] = near[near.len() / 2];
            }
        }
    }
    let top = bright_level(&filled);
    let scale = if top > 0.0 { 255.0 / top } else { 1.0 };
    GrayImage::from_fn(cloud.width, cloud.height, |x, y| {
        let i = filled[(y * cloud.width + x) as usize] as f64;
        image::Luma([(i * scale).round().min(255.0) as u8])
    })
}

/// The intensity the brightest 0.5% of pixels reach (0 for no pixels): the
/// board's white at any distance, without a few hot pixels.
pub fn bright_level(intensity: &[u16]) -> f64 {
    if intensity.is_empty() {
        return 0.0;
    }
    let mut v = intensity.to_vec();
    let k = (((v.len() as f64) * 0.995) as usize).min(v.len() - 1);
    *v.select_nth_unstable(k).1 as f64
}

/// The board in one ToF view.
#[derive(Clone, Debug)]
pub struct BoardPoints {
    /// Circle centres in the ToF frame (metres), board order.
    pub centres: Vec<Point3<f64>>,
    /// Sub-pixel centres used, after the homography fit.
    pub pixels: Vec<Point2<f64>>,
    pub plane: Plane,
    pub plane_rms_m: f64,
    pub plane_points: usize,
}

/// 3D circle centres of a detected board. `circle_radius_m` keeps the dark
/// circles (and a margin for blur and flying pixels) out of the plane fit.
pub fn board_points(
    cloud: &TofCloud,
    rays: &TofRays,
    det: &GridDetection,
    board: &BoardSpec,
    circle_radius_m: f64,
) -> Result<BoardPoints, TofError> {
    let cells = board.cells();
    let lattice: Vec<Point2<f64>> = cells
        .iter()
        .map(|&(x, y)| Point2::new(x as f64, y as f64))
        .collect();
    let h = det.homography;
    // Board points: inside the grid's outline plus most of a spacing (a
    // narrower plate's margin lets floor points in, which RANSAC rejects),
    // away from every circle by its radius and a pixel of blur, but never
    // so far that a small, distant board keeps no points between circles.
    let hi = cells
        .iter()
        .fold((0i32, 0i32), |a, c| (a.0.max(c.0), a.1.max(c.1)));
    let keep_out = (circle_radius_m / board.spacing_m + 1.0 / det.step_px.max(1.0)).min(0.45);
    const MARGIN: f64 = 0.8;
    let inv = h
        .matrix()
        .try_inverse()
        .ok_or_else(|| TofError::NoPlane("degenerate grid".into()))?;
    let inv = super::homography::Homography::from_matrix(inv);
    let (lo_m, hx, hy) = (-MARGIN, hi.0 as f64 + MARGIN, hi.1 as f64 + MARGIN);
    let corners =
        [(lo_m, lo_m), (hx, lo_m), (lo_m, hy), (hx, hy)].map(|(x, y)| h.apply(&Point2::new(x, y)));
    let (x0, x1) = corners
        .iter()
        .fold((f64::MAX, f64::MIN), |a, c| (a.0.min(c.x), a.1.max(c.x)));
    let (y0, y1) = corners
        .iter()
        .fold((f64::MAX, f64::MIN), |a, c| (a.0.min(c.y), a.1.max(c.y)));
    let w = cloud.width as i64;
    let mut pts = Vec::new();
    for y in (y0.floor() as i64).max(0)..=(y1.ceil() as i64).min(cloud.height as i64 - 1) {
        for x in (x0.floor() as i64).max(0)..=(x1.ceil() as i64).min(w - 1) {
            let Some(p) = cloud.points[(y * w + x) as usize] else {
                continue;
            };
            let q = inv.apply(&Point2::new(x as f64, y as f64));
            if q.x < lo_m || q.y < lo_m || q.x > hx || q.y > hy {
                continue;
            }
            let near = lattice.iter().any(|l| (l - q).norm() < keep_out);
            if !near {
                pts.push(Point3::new(p.x as f64, p.y as f64, p.z as f64));
            }
        }
    }
    if pts.len() < 30 {
        return Err(TofError::BoardTooSparse(pts.len()));
    }
    let params = FloorParams {
        threshold_m: 0.01,
        iterations: 200,
        max_tilt_from_prior_rad: 0.0,
        max_shift_from_prior_m: 0.0,
        seed: 7,
    };
    let fit = fit_floor(&pts, &params, None).map_err(TofError::Plane)?;
    let plane = fit.plane;
    let first = smoothed_rays(rays, &lattice, &det.centres);
    let first_centres = on_plane(&plane, &first)?;
    // A blob's grey centroid is the centroid of the circle's image, not the
    // image of its centre; on a near, tilted board the difference is a
    // tenth of a millimetre, the same way on every circle of the view.
    let (u, v) = plane_axes(&plane.normal);
    let far = |p: &Point3<f64>| rays.pixel(p).unwrap_or(Point2::new(1e6, 1e6));
    let unbiased: Vec<Point2<f64>> = det
        .centres
        .iter()
        .zip(&first_centres)
        .map(|(c, p)| c - circle_centroid_bias(&far, p, &u, &v, circle_radius_m))
        .collect();
    let ray_xy = smoothed_rays(rays, &lattice, &unbiased);
    let centres = on_plane(&plane, &ray_xy)?;
    let pixels: Vec<Point2<f64>> = ray_xy
        .iter()
        .zip(&unbiased)
        .map(|(n, c)| rays.pixel(&Point3::new(n.x, n.y, 1.0)).unwrap_or(*c))
        .collect();
    Ok(BoardPoints {
        centres,
        pixels,
        plane,
        plane_rms_m: fit.rms_m,
        plane_points: fit.inliers,
    })
}

/// The circle centres of a plane lie on one homography of the board in
/// undistorted ray coordinates: fitting it there averages the centroid
/// noise of small circles without bending the lens straight.
fn smoothed_rays(
    rays: &TofRays,
    lattice: &[Point2<f64>],
    centres: &[Point2<f64>],
) -> Vec<Point2<f64>> {
    let detected: Vec<Point2<f64>> = centres
        .iter()
        .map(|c| Point2::from(rays.ray(c).xy()))
        .collect();
    match homography(lattice, &detected) {
        Some(h) => lattice.iter().map(|l| h.apply(l)).collect(),
        None => detected,
    }
}

/// Where the rays (undistorted `x/z`, `y/z`) meet the board plane.
pub fn on_plane(plane: &Plane, ray_xy: &[Point2<f64>]) -> Result<Vec<Point3<f64>>, TofError> {
    ray_xy
        .iter()
        .map(|n| {
            let r = Vector3::new(n.x, n.y, 1.0);
            let den = plane.normal.dot(&r);
            if den.abs() < 1e-9 {
                return Err(TofError::NoPlane("the board is seen edge-on".into()));
            }
            let t = -plane.d / den;
            if t <= 0.0 {
                return Err(TofError::NoPlane(
                    "the board plane lies behind the ToF camera".into(),
                ));
            }
            Ok(Point3::from(r * t))
        })
        .collect()
}
