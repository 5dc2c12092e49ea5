//! 3D circle centres from the ToF camera.
//!
//! The dark circles return little light, so the depth under a circle is the
//! noisiest (or missing) on the board; the pixel under a centre is not used.
//! Instead: fit a plane to the board's light surface around the circles
//! (RANSAC, then least squares on the inliers), and intersect the ray
//! through each sub-pixel circle centre with it. The rays come from the
//! cloud itself: every valid pixel's point lies on its pixel's ray, so a
//! pinhole fitted to (pixel, x/z, y/z) over the whole frame gives the ray of
//! any sub-pixel position, with the fit's residual as a check.

use super::board::BoardSpec;
use super::grid::GridDetection;
use super::homography::homography;
use crate::cloud::floor::{fit_floor, FloorParams, Plane};
use crate::frame::TofCloud;
use image::GrayImage;
use nalgebra::{Point2, Point3, Vector3};

/// Pinhole model of the ToF pixel rays: `u = fx x/z + cx`, `v = fy y/z + cy`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TofRays {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// RMS pixel residual of the fit (near 0 for an undistorted cloud).
    pub rms_px: f64,
}

impl TofRays {
    pub fn ray(&self, px: &Point2<f64>) -> Vector3<f64> {
        Vector3::new((px.x - self.cx) / self.fx, (px.y - self.cy) / self.fy, 1.0)
    }

    pub fn pixel(&self, p: &Point3<f64>) -> Point2<f64> {
        Point2::new(self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy)
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TofError {
    #[error("the ToF frame has only {0} valid points; the rays cannot be fitted")]
    TooFewPoints(usize),
    #[error("only {0} valid ToF points on the board around the circles; at least 30 are needed for its plane")]
    BoardTooSparse(usize),
    #[error("the board plane does not fit the ToF points ({0})")]
    NoPlane(String),
}

/// Fits the pinhole rays to the cloud, one axis at a time (two linear
/// regressions; subsampled, the frame has 300k points).
pub fn fit_rays(cloud: &TofCloud) -> Result<TofRays, TofError> {
    let w = cloud.width as usize;
    let mut sx = [0.0f64; 5];
    let mut sy = [0.0f64; 5];
    let mut n = 0usize;
    for (i, p) in cloud.valid_points().step_by(7) {
        if p.z <= 0.0 {
            continue;
        }
        let (u, v) = ((i % w) as f64, (i / w) as f64);
        let (a, b) = (p.x as f64 / p.z as f64, p.y as f64 / p.z as f64);
        for (s, t, q) in [(&mut sx, a, u), (&mut sy, b, v)] {
            s[0] += t;
            s[1] += t * t;
            s[2] += q;
            s[3] += t * q;
            s[4] += q * q;
        }
        n += 1;
    }
    if n < 100 {
        return Err(TofError::TooFewPoints(n));
    }
    let nf = n as f64;
    let line = |s: &[f64; 5]| {
        let den = nf * s[1] - s[0] * s[0];
        let f = (nf * s[3] - s[0] * s[2]) / den;
        let c = (s[2] - f * s[0]) / nf;
        // Residual sum of squares of q - (f t + c).
        let rss =
            s[4] - 2.0 * f * s[3] - 2.0 * c * s[2] + f * f * s[1] + 2.0 * f * c * s[0] + nf * c * c;
        (f, c, rss.max(0.0))
    };
    let (fx, cx, rx) = line(&sx);
    let (fy, cy, ry) = line(&sy);
    Ok(TofRays {
        fx,
        fy,
        cx,
        cy,
        rms_px: ((rx + ry) / nf).sqrt(),
    })
}

/// Rays from the camera's factory intrinsics (the Helios2's
/// `CalibFocalLengthX/Y`, `CalibOpticalCenterX/Y`), with their RMS
/// disagreement with the cloud as the check.
pub fn factory_rays(cloud: &TofCloud, focal: [f64; 2], centre: [f64; 2]) -> TofRays {
    let w = cloud.width as usize;
    let (mut ss, mut n) = (0.0, 0usize);
    for (i, p) in cloud.valid_points().step_by(7) {
        if p.z <= 0.0 {
            continue;
        }
        let du = focal[0] * p.x as f64 / p.z as f64 + centre[0] - (i % w) as f64;
        let dv = focal[1] * p.y as f64 / p.z as f64 + centre[1] - (i / w) as f64;
        ss += du * du + dv * dv;
        n += 1;
    }
    TofRays {
        fx: focal[0],
        fy: focal[1],
        cx: centre[0],
        cy: centre[1],
        rms_px: if n > 0 {
            (ss / n as f64).sqrt()
        } else {
            f64::NAN
        },
    }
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
            let mut near: Vec<u16> = Vec::with_capacity(8);
            for (dx, dy) in [
                (-1, -1),
                (0, -1),
                (1, -1),
                (-1, 0),
                (1, 0),
                (-1, 1),
                (0, 1),
                (1, 1),
            ] {
                let (nx, ny) = (x + dx, y + dy);
                if nx >= 0 && ny >= 0 && nx < w && ny < h {
                    let j = (ny * w + nx) as usize;
                    if cloud.points[j].is_some() {
                        near.push(cloud.intensity[j]);
                    }
                }
            }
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
    // The circle centres of a plane seen by a pinhole lie on one homography
    // of the board: fitting it averages the centroid noise of small circles.
    // Only when the rays are a pinhole (the fit residual says so).
    let pixels: Vec<Point2<f64>> = match (rays.rms_px < 0.05)
        .then(|| homography(&lattice, &det.centres))
        .flatten()
    {
        Some(h) => lattice.iter().map(|l| h.apply(l)).collect(),
        None => det.centres.clone(),
    };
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
    let fit = fit_floor(&pts, &params, None).map_err(|e| TofError::NoPlane(e.to_string()))?;
    let plane = fit.plane;
    let centres: Result<Vec<Point3<f64>>, TofError> = pixels
        .iter()
        .map(|px| {
            let r = rays.ray(px);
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
        .collect();
    Ok(BoardPoints {
        centres: centres?,
        pixels,
        plane,
        plane_rms_m: fit.rms_m,
        plane_points: fit.inliers,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tilted plane seen by a pinhole ToF camera, every fifth pixel missing.
    fn plane_cloud(fx: f64, fy: f64, cx: f64, cy: f64) -> TofCloud {
        let (w, h) = (160u32, 120u32);
        let mut points = Vec::new();
        for v in 0..h {
            for u in 0..w {
                let ray = Vector3::new((u as f64 - cx) / fx, (v as f64 - cy) / fy, 1.0);
                // z = 3 + 0.2 x: solve along the ray.
                let t = 3.0 / (1.0 - 0.2 * ray.x);
                let p = ray * t;
                points.push(
                    ((u + v) % 5 != 0).then(|| Point3::new(p.x as f32, p.y as f32, p.z as f32)),
                );
            }
        }
        TofCloud {
            width: w,
            height: h,
            intensity: vec![1000; (w * h) as usize],
            points,
        }
    }

    #[test]
    fn rays_are_recovered_from_the_cloud_and_factory_values_checked() {
        let cloud = plane_cloud(116.0, 118.0, 79.5, 59.5);
        let r = fit_rays(&cloud).unwrap();
        assert!(
            (r.fx - 116.0).abs() < 0.01 && (r.cy - 59.5).abs() < 0.01,
            "{r:?}"
        );
        assert!(r.rms_px < 0.01);
        let good = factory_rays(&cloud, [116.0, 118.0], [79.5, 59.5]);
        let bad = factory_rays(&cloud, [116.0, 118.0], [82.0, 59.5]);
        assert!(
            good.rms_px < 0.01 && bad.rms_px > 2.0,
            "{} {}",
            good.rms_px,
            bad.rms_px
        );
        let empty = TofCloud {
            points: vec![None; cloud.points.len()],
            ..cloud
        };
        assert_eq!(fit_rays(&empty).unwrap_err(), TofError::TooFewPoints(0));
    }
}
