//! Planes fitted to points, the one plane fit of the crate: the winze floor
//! (RANSAC over the cloud, refined by least squares on the inliers) and, by
//! the same fit, a calibration board seen by the ToF camera. With the
//! previous frame's plane as a prior, candidates that tilt far from it are
//! rejected, so rocks covering most of the floor cannot tip the plane onto
//! their tops. A leaf: points in, a plane out.

use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A plane with `height(X) = normal . X + d`, `normal` a unit vector pointing
/// towards the cameras (so the camera origin has height `d > 0`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    pub normal: Vector3<f64>,
    pub d: f64,
}

impl Plane {
    pub fn height(&self, p: &Point3<f64>) -> f64 {
        self.normal.dot(&p.coords) + self.d
    }

    /// Orients the plane so that the origin (the camera) is on its positive side.
    fn facing_origin(normal: Vector3<f64>, d: f64) -> Plane {
        if d < 0.0 {
            Plane {
                normal: -normal,
                d: -d,
            }
        } else {
            Plane { normal, d }
        }
    }

    pub fn through(a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>) -> Option<Plane> {
        let n = (b - a).cross(&(c - a));
        let len = n.norm();
        if len < 1e-9 {
            return None;
        }
        let n = n / len;
        Some(Plane::facing_origin(n, -n.dot(&a.coords)))
    }

    pub fn angle_to(&self, other: &Plane) -> f64 {
        self.normal.dot(&other.normal).clamp(-1.0, 1.0).acos()
    }
}

/// Two unit vectors (e1, e2) spanning the plane whose unit normal is `n`,
/// with (e1, e2, n) right-handed: the one basis of a plane in the crate.
pub fn axes(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = n.cross(&helper).normalize();
    (e1, n.cross(&e1))
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloorFit {
    pub plane: Plane,
    pub rms_m: f64,
    pub inliers: usize,
}

#[derive(Clone, Copy, Debug)]
pub struct FloorParams {
    pub threshold_m: f64,
    pub iterations: u32,
    /// Candidates further than this from the prior's normal are rejected.
    pub max_tilt_from_prior_rad: f64,
    /// ... and candidates whose distance from the camera moved more than this.
    pub max_shift_from_prior_m: f64,
    pub seed: u64,
}

#[derive(Clone, Debug, thiserror::Error, PartialEq)]
pub enum FloorError {
    #[error("floor plane: only {0} valid points, at least 3 are needed")]
    TooFewPoints(usize),
    #[error("floor plane: no plane is supported by at least {needed} of {total} points")]
    NoSupport { needed: usize, total: usize },
}

/// The one least-squares plane fit: the mean of the points and the
/// smallest principal axis of their scatter (the plane's normal, either
/// sign); `None` for fewer than 3 points. The iterator is walked twice.
pub fn smallest_axis(
    points: impl Iterator<Item = Vector3<f64>> + Clone,
) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let (sum, n) = points
        .clone()
        .fold((Vector3::zeros(), 0usize), |(a, n), p| (a + p, n + 1));
    if n < 3 {
        return None;
    }
    let mean = sum / n as f64;
    let cov = points.fold(Matrix3::zeros(), |a, p| {
        let d = p - mean;
        a + d * d.transpose()
    });
    let eig = SymmetricEigen::new(cov);
    let (i, _) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .fold(
            (0, f64::INFINITY),
            |b, (i, &v)| if v < b.1 { (i, v) } else { b },
        );
    Some((eig.eigenvectors.column(i).into_owned(), mean))
}

/// RMS height off `plane` of the points within `band_m` of it (all of them
/// at infinity): a fit's residual, or the floor's noise about a plane that
/// was not fitted to these points (a fixed floor, marks), measured over a
/// band as RANSAC measures its inliers'.
pub fn rms_within(plane: &Plane, points: &[Point3<f64>], band_m: f64) -> f64 {
    let (sum, n) = points
        .iter()
        .map(|p| plane.height(p))
        .filter(|h| h.abs() <= band_m)
        .fold((0.0, 0usize), |(s, n), h| (s + h * h, n + 1));
    if n == 0 {
        0.0
    } else {
        (sum / n as f64).sqrt()
    }
}

/// Least-squares plane through points (smallest principal axis).
pub fn fit_lsq(points: &[Point3<f64>]) -> Result<FloorFit, FloorError> {
    let Some((n, mean)) = smallest_axis(points.iter().map(|p| p.coords)) else {
        return Err(FloorError::TooFewPoints(points.len()));
    };
    let plane = Plane::facing_origin(n, -n.dot(&mean));
    Ok(FloorFit {
        plane,
        rms_m: rms_within(&plane, points, f64::INFINITY),
        inliers: points.len(),
    })
}

/// RANSAC floor fit with optional prior, refined on the inliers.
pub fn fit_floor(
    points: &[Point3<f64>],
    params: &FloorParams,
    prior: Option<&Plane>,
) -> Result<FloorFit, FloorError> {
    if points.len() < 3 {
        return Err(FloorError::TooFewPoints(points.len()));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    // Scoring on a subsample keeps RANSAC cheap on a 300k-point cloud.
    let step = (points.len() / 4000).max(1);
    let sample: Vec<Point3<f64>> = points.iter().step_by(step).copied().collect();
    let count = |pl: &Plane| {
        sample
            .iter()
            .filter(|p| pl.height(p).abs() <= params.threshold_m)
            .count()
    };
    let mut best: Option<(Plane, usize)> = prior.map(|p| (*p, count(p)));
    for _ in 0..params.iterations {
        let pick = |rng: &mut ChaCha8Rng| sample[rng.gen_range(0..sample.len())];
        let Some(cand) = Plane::through(&pick(&mut rng), &pick(&mut rng), &pick(&mut rng)) else {
            continue;
        };
        if let Some(pr) = prior {
            if cand.angle_to(pr) > params.max_tilt_from_prior_rad
                || (cand.d - pr.d).abs() > params.max_shift_from_prior_m
            {
                continue;
            }
        }
        let n = count(&cand);
        if best.is_none_or(|(_, b)| n > b) {
            best = Some((cand, n));
        }
    }
    let needed = (sample.len() / 10).max(3);
    let (plane, support) = best.ok_or(FloorError::NoSupport {
        needed,
        total: sample.len(),
    })?;
    if support < needed {
        return Err(FloorError::NoSupport {
            needed,
            total: sample.len(),
        });
    }
    // Least squares on at most ~60k points: the plane is as good, and the
    // refinement is a third of the floor's cost.
    let stride = (points.len() / 60_000).max(1);
    let inliers: Vec<Point3<f64>> = points
        .iter()
        .step_by(stride)
        .filter(|p| plane.height(p).abs() <= params.threshold_m)
        .copied()
        .collect();
    let mut fit = fit_lsq(&inliers)?;
    // A second pass with a tighter band around the refined plane removes the
    // rock feet that the first band let in.
    let tight: Vec<Point3<f64>> = inliers
        .iter()
        .filter(|p| {
            fit.plane.height(p).abs()
                <= params.threshold_m * 0.5 + 2.5 * fit.rms_m.min(params.threshold_m)
        })
        .copied()
        .collect();
    if tight.len() >= 3 {
        fit = fit_lsq(&tight)?;
    }
    Ok(fit)
}

/// One plane from planes fitted to the same floor frame by frame (the
/// marks' planes): three points per plane (its foot and a step along each
/// axis), fitted by least squares. Its RMS is the frames' RMS over all;
/// also returns the largest angle (radians) between a frame's plane and
/// the pooled one.
pub fn pool_fits(fits: &[FloorFit]) -> Result<(FloorFit, f64), FloorError> {
    let pts: Vec<Point3<f64>> = fits
        .iter()
        .flat_map(|f| {
            let (e1, e2) = axes(&f.plane.normal);
            let foot = Point3::from(-f.plane.normal * f.plane.d);
            [foot, foot + e1, foot + e2]
        })
        .collect();
    let pooled = fit_lsq(&pts)?;
    let spread = fits
        .iter()
        .map(|f| f.plane.angle_to(&pooled.plane))
        .fold(0.0, f64::max);
    let rms = (fits.iter().map(|f| f.rms_m.powi(2)).sum::<f64>() / fits.len() as f64).sqrt();
    Ok((
        FloorFit {
            rms_m: rms,
            ..pooled
        },
        spread,
    ))
}

/// One plane from many frames of the same floor (an empty winze): each
/// frame's RANSAC inliers, pooled, refined by least squares. Also returns
/// the largest angle (radians) between a frame's own plane and the pooled one.
pub fn fit_floor_frames(
    frames: &[Vec<Point3<f64>>],
    params: &FloorParams,
) -> Result<(FloorFit, f64), FloorError> {
    let mut planes = Vec::new();
    let mut pooled: Vec<Point3<f64>> = Vec::new();
    let mut last_err = FloorError::TooFewPoints(0);
    for (k, pts) in frames.iter().enumerate() {
        let p = FloorParams {
            seed: params.seed.wrapping_add(k as u64),
            ..*params
        };
        match fit_floor(pts, &p, None) {
            Ok(fit) => {
                let step = (pts.len() / 20_000).max(1);
                pooled.extend(
                    pts.iter()
                        .step_by(step)
                        .filter(|q| fit.plane.height(q).abs() <= 2.5 * fit.rms_m.max(1e-4))
                        .copied(),
                );
                planes.push(fit.plane);
            }
            Err(e) => last_err = e,
        }
    }
    if planes.is_empty() {
        return Err(last_err);
    }
    let fit = fit_lsq(&pooled)?;
    let spread = planes
        .iter()
        .map(|p| p.angle_to(&fit.plane))
        .fold(0.0, f64::max);
    Ok((fit, spread))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn floor_points(n: usize, seed: u64) -> (Plane, Vec<Point3<f64>>) {
        let normal = Vector3::new(0.0, -0.08, -1.0).normalize();
        let plane = Plane { normal, d: 5.0 };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let e1 = normal.cross(&Vector3::x()).normalize();
        let e2 = normal.cross(&e1);
        let foot = -normal * plane.d;
        let pts = (0..n)
            .map(|_| {
                let (a, b): (f64, f64) = (rng.gen_range(-2.5..2.5), rng.gen_range(-2.0..2.0));
                Point3::from(foot + e1 * a + e2 * b + normal * rng.gen_range(-0.004..0.004))
            })
            .collect();
        (plane, pts)
    }

    fn params() -> FloorParams {
        FloorParams {
            threshold_m: 0.02,
            iterations: 200,
            max_tilt_from_prior_rad: 3f64.to_radians(),
            max_shift_from_prior_m: 0.1,
            seed: 1,
        }
    }

    #[test]
    fn ransac_recovers_plane_with_40_percent_outliers() {
        let (truth, mut pts) = floor_points(6000, 2);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for p in pts.iter_mut().take(2400) {
            *p += truth.normal * rng.gen_range(0.1..1.0);
        }
        let fit = fit_floor(&pts, &params(), None).unwrap();
        assert!(fit.plane.angle_to(&truth).to_degrees() < 0.2, "{fit:?}");
        assert!((fit.plane.d - truth.d).abs() < 0.005);
    }

    #[test]
    fn prior_keeps_floor_when_rocks_cover_70_percent() {
        // 70% of the points on one big flat rock top 0.5 m above the floor.
        let (truth, mut pts) = floor_points(6000, 4);
        for p in pts.iter_mut().take(4200) {
            *p += truth.normal * 0.5;
        }
        let without = fit_floor(&pts, &params(), None).unwrap();
        assert!(
            (without.plane.d - (truth.d - 0.5)).abs() < 0.02,
            "without a prior the rock top wins"
        );
        // The rock top is parallel to the floor: the prior holds the plane
        // by its distance as well as by its tilt.
        let with = fit_floor(&pts, &params(), Some(&truth)).unwrap();
        assert!((with.plane.d - truth.d).abs() < 0.005, "{with:?}");
    }

    #[test]
    fn many_frames_pool_into_one_plane() {
        let frames: Vec<Vec<Point3<f64>>> = (0..4).map(|s| floor_points(3000, 10 + s).1).collect();
        let (truth, _) = floor_points(1, 0);
        let (fit, spread) = fit_floor_frames(&frames, &params()).unwrap();
        assert!(fit.plane.angle_to(&truth).to_degrees() < 0.05);
        assert!((fit.plane.d - truth.d).abs() < 0.002);
        assert!(spread.to_degrees() < 0.2 && fit.rms_m < 0.004);
        assert!(fit_floor_frames(&[vec![Point3::origin()]], &params()).is_err());
    }

    #[test]
    fn too_few_points_is_an_error_not_nan() {
        let e = fit_floor(
            &[Point3::origin(), Point3::new(1.0, 0.0, 0.0)],
            &params(),
            None,
        )
        .unwrap_err();
        assert_eq!(e, FloorError::TooFewPoints(2));
    }
}
