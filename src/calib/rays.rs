//! The ToF camera's pixel rays, taken from its own cloud.
//!
//! Every valid pixel's point lies on that pixel's ray, so the cloud carries
//! the lens: (x/z, y/z) per pixel. A pinhole fitted to it is right only for
//! an undistorted lens, and millimetres off in the rig translation for an
//! ordinary one (k1 of a few hundredths over the Helios2's 69 degrees).
//! Instead the full OpenCV lens (pinhole and k1, k2, p1, p2, k3) is fitted
//! to the valid pixels: that smooths the cloud's quantisation and fills its
//! holes (the dark calibration circles return no depth). What the model
//! leaves is kept as a coarse correction grid, so a lens the model does not
//! describe still gets its rays from the cloud.

use super::lm::{levenberg_marquardt, LeastSquares};
use super::model::Intrinsics;
use super::zhang::intrinsics_from;
use crate::frame::TofCloud;
use nalgebra::{DMatrix, DVector, Point2, Point3, Vector2, Vector3};

/// Pixels per side of a correction cell.
const CELL_PX: usize = 16;
/// Every `SAMPLE_STEP`-th pixel in each direction takes part in the lens fit.
const SAMPLE_STEP: usize = 6;

/// The rays of a ToF camera: a fitted lens and the residual it leaves.
#[derive(Clone, Debug, PartialEq)]
pub struct TofRays {
    /// The lens fitted to the cloud (pixel = `lens.project(point)`).
    pub lens: Intrinsics,
    /// RMS pixel residual of the lens fit over the valid pixels: near 0
    /// when the cloud follows a lens, large when it has been resampled or
    /// filtered.
    pub rms_px: f64,
    /// Pixels the fit used.
    pub samples: usize,
    /// The frame the rays are for, pixels.
    pub size: (u32, u32),
    correction: Correction,
}

/// The residual the lens leaves, averaged per cell and read bilinearly.
#[derive(Clone, Debug, PartialEq)]
struct Correction {
    cols: usize,
    rows: usize,
    /// Pixel offset (observed - lens) per cell, row-major.
    cells: Vec<Vector2<f64>>,
}

impl Correction {
    fn none() -> Correction {
        Correction {
            cols: 1,
            rows: 1,
            cells: vec![Vector2::zeros()],
        }
    }

    fn at(&self, px: &Point2<f64>) -> Vector2<f64> {
        // Cell centres sit at (i + 0.5) CELL_PX - 0.5 in pixel coordinates.
        let gx = ((px.x + 0.5) / CELL_PX as f64 - 0.5).clamp(0.0, (self.cols - 1) as f64);
        let gy = ((px.y + 0.5) / CELL_PX as f64 - 0.5).clamp(0.0, (self.rows - 1) as f64);
        let (x0, y0) = (gx.floor() as usize, gy.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(self.cols - 1), (y0 + 1).min(self.rows - 1));
        let (fx, fy) = (gx - x0 as f64, gy - y0 as f64);
        let c = |x: usize, y: usize| self.cells[y * self.cols + x];
        (c(x0, y0) * (1.0 - fx) + c(x1, y0) * fx) * (1.0 - fy)
            + (c(x0, y1) * (1.0 - fx) + c(x1, y1) * fx) * fy
    }

    fn largest_px(&self) -> f64 {
        self.cells.iter().map(|c| c.norm()).fold(0.0, f64::max)
    }
}

impl TofRays {
    /// Rays of a known lens, without a correction (a camera's factory
    /// values, or a test's truth).
    pub fn from_lens(lens: Intrinsics, size: (u32, u32)) -> TofRays {
        TofRays {
            lens,
            rms_px: 0.0,
            samples: 0,
            size,
            correction: Correction::none(),
        }
    }

    /// Normalised ray `(x/z, y/z, 1)` through a sub-pixel position.
    pub fn ray(&self, px: &Point2<f64>) -> Vector3<f64> {
        let n = self.lens.unproject(&(px - self.correction.at(px)));
        Vector3::new(n.x, n.y, 1.0)
    }

    /// The sub-pixel position a point in the ToF frame falls on.
    pub fn pixel(&self, p: &Point3<f64>) -> Option<Point2<f64>> {
        let q = self.lens.project(p)?;
        Some(q + self.correction.at(&q))
    }

    /// The largest correction the grid applies on top of the lens, pixels.
    pub fn correction_px(&self) -> f64 {
        self.correction.largest_px()
    }

    /// How far another ray model's pixels lie from these over the
    /// frame: (RMS, largest), pixels.
    pub fn disagreement_px(&self, other: &TofRays) -> (f64, f64) {
        let (mut ss, mut n, mut worst) = (0.0, 0usize, 0.0f64);
        for v in (0..self.size.1).step_by(CELL_PX / 2) {
            for u in (0..self.size.0).step_by(CELL_PX / 2) {
                let px = Point2::new(u as f64, v as f64);
                let Some(q) = other.pixel(&Point3::from(self.ray(&px))) else {
                    continue;
                };
                let e = (q - px).norm();
                ss += e * e;
                worst = worst.max(e);
                n += 1;
            }
        }
        ((ss / n.max(1) as f64).sqrt(), worst)
    }
}

#[derive(Clone, Debug, thiserror::Error, PartialEq)]
pub enum RaysError {
    #[error("the ToF frame has only {0} valid points; its rays cannot be fitted")]
    TooFewPoints(usize),
}

/// One valid pixel: where it is and the ray its point lies on.
struct Sample {
    px: Point2<f64>,
    n: Vector2<f64>,
}

/// Fits the ToF rays to a cloud.
pub fn fit_rays(cloud: &TofCloud) -> Result<TofRays, RaysError> {
    let w = cloud.width as usize;
    let samples: Vec<Sample> = cloud
        .valid_points()
        .filter(|(i, p)| {
            p.z > 0.0 && (i % w).is_multiple_of(SAMPLE_STEP) && (i / w).is_multiple_of(SAMPLE_STEP)
        })
        .map(|(i, p)| Sample {
            px: Point2::new((i % w) as f64, (i / w) as f64),
            n: Vector2::new(p.x as f64 / p.z as f64, p.y as f64 / p.z as f64),
        })
        .collect();
    if samples.len() < 100 {
        return Err(RaysError::TooFewPoints(samples.len()));
    }
    let start = pinhole(&samples);
    let fit = levenberg_marquardt(&LensFit { samples: &samples }, start, 20);
    let lens = lens_of(&fit.x);
    let rms_px = (fit.cost() / samples.len() as f64).sqrt();
    Ok(TofRays {
        lens,
        rms_px,
        samples: samples.len(),
        size: (cloud.width, cloud.height),
        correction: correction(cloud, &lens),
    })
}

/// The least-squares pinhole, one axis at a time: the lens fit's start.
fn pinhole(samples: &[Sample]) -> DVector<f64> {
    let line = |t: &dyn Fn(&Sample) -> (f64, f64)| {
        let (mut s, mut st, mut stt, mut sq, mut stq) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for x in samples {
            let (t, q) = t(x);
            s += 1.0;
            st += t;
            stt += t * t;
            sq += q;
            stq += t * q;
        }
        let f = (s * stq - st * sq) / (s * stt - st * st);
        (f, (sq - f * st) / s)
    };
    let (fx, cx) = line(&|x| (x.n.x, x.px.x));
    let (fy, cy) = line(&|x| (x.n.y, x.px.y));
    DVector::from_vec(vec![fx, fy, cx, cy, 0.0, 0.0, 0.0, 0.0, 0.0])
}

/// Parameters: fx, fy, cx, cy, k1, k2, p1, p2, k3.
fn lens_of(x: &DVector<f64>) -> Intrinsics {
    intrinsics_from(x.as_slice())
}

/// Pixel residuals of a lens against the samples.
struct LensFit<'a> {
    samples: &'a [Sample],
}

impl LeastSquares for LensFit<'_> {
    fn residuals(&self, x: &DVector<f64>) -> DVector<f64> {
        let lens = lens_of(x);
        let mut r = DVector::zeros(2 * self.samples.len());
        for (i, s) in self.samples.iter().enumerate() {
            let d = lens.dist.distort(s.n);
            r[2 * i] = lens.k[(0, 0)] * d.x + lens.k[(0, 2)] - s.px.x;
            r[2 * i + 1] = lens.k[(1, 1)] * d.y + lens.k[(1, 2)] - s.px.y;
        }
        r
    }

    /// Analytic: the model is linear in the focal lengths and centre, and
    /// the distortion terms are polynomials of the ray.
    fn jacobian(&self, x: &DVector<f64>) -> DMatrix<f64> {
        let lens = lens_of(x);
        let (fx, fy) = (x[0], x[1]);
        let mut j = DMatrix::zeros(2 * self.samples.len(), 9);
        for (i, s) in self.samples.iter().enumerate() {
            let (a, b) = (s.n.x, s.n.y);
            let r2 = a * a + b * b;
            let d = lens.dist.distort(s.n);
            // d(xd, yd) / d(k1, k2, p1, p2, k3)
            let dx = [
                a * r2,
                a * r2 * r2,
                2.0 * a * b,
                r2 + 2.0 * a * a,
                a * r2 * r2 * r2,
            ];
            let dy = [
                b * r2,
                b * r2 * r2,
                r2 + 2.0 * b * b,
                2.0 * a * b,
                b * r2 * r2 * r2,
            ];
            let (ru, rv) = (2 * i, 2 * i + 1);
            j[(ru, 0)] = d.x;
            j[(ru, 2)] = 1.0;
            j[(rv, 1)] = d.y;
            j[(rv, 3)] = 1.0;
            for k in 0..5 {
                j[(ru, 4 + k)] = fx * dx[k];
                j[(rv, 4 + k)] = fy * dy[k];
            }
        }
        j
    }
}

/// Mean residual (observed pixel - lens pixel) per cell over every valid
/// pixel; cells without any keep the lens as it is.
fn correction(cloud: &TofCloud, lens: &Intrinsics) -> Correction {
    let (w, h) = (cloud.width as usize, cloud.height as usize);
    let (cols, rows) = (w.div_ceil(CELL_PX).max(1), h.div_ceil(CELL_PX).max(1));
    let mut sum = vec![Vector2::zeros(); cols * rows];
    let mut count = vec![0usize; cols * rows];
    for (i, p) in cloud.valid_points() {
        if p.z <= 0.0 {
            continue;
        }
        let Some(q) = lens.project(&p.cast::<f64>()) else {
            continue;
        };
        let (u, v) = (i % w, i / w);
        let c = (v / CELL_PX) * cols + u / CELL_PX;
        sum[c] += Vector2::new(u as f64 - q.x, v as f64 - q.y);
        count[c] += 1;
    }
    let cells = sum
        .iter()
        .zip(&count)
        .map(|(s, &n)| {
            if n > 0 {
                s / n as f64
            } else {
                Vector2::zeros()
            }
        })
        .collect();
    Correction { cols, rows, cells }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::model::{camera_matrix, Distortion};

    /// A tilted plane seen through `lens`, every fifth pixel missing.
    fn plane_cloud(lens: &Intrinsics) -> TofCloud {
        let (w, h) = (160u32, 120u32);
        let mut points = Vec::new();
        for v in 0..h {
            for u in 0..w {
                let n = lens.unproject(&Point2::new(u as f64, v as f64));
                // z = 3 + 0.2 x: solve along the ray.
                let t = 3.0 / (1.0 - 0.2 * n.x);
                let p = Vector3::new(n.x, n.y, 1.0) * t;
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

    fn lens(dist: [f64; 5]) -> Intrinsics {
        Intrinsics {
            k: camera_matrix(116.0, 117.0, 81.0, 58.5),
            dist: Distortion::from_array(dist),
        }
    }

    #[test]
    fn a_distorted_lens_is_recovered_and_its_rays_are_exact() {
        let truth = lens([-0.06, 0.03, 0.001, -0.0008, -0.008]);
        let cloud = plane_cloud(&truth);
        let r = fit_rays(&cloud).unwrap();
        assert!(r.rms_px < 1e-3, "{r:?}");
        let (rms, worst) = r.disagreement_px(&TofRays::from_lens(truth, (160, 120)));
        assert!(rms < 1e-3 && worst < 5e-3, "{rms} {worst}");
        // A sub-pixel position's ray, near a corner where the lens bends most.
        let px = Point2::new(150.3, 7.7);
        let ray = r.ray(&px);
        let n = truth.unproject(&px);
        assert!((ray.xy() - n).norm() * 116.0 < 1e-3, "{ray:?} {n:?}");
        // A pinhole cannot: the same cloud's best pinhole is pixels off.
        let samples: Vec<Sample> = cloud
            .valid_points()
            .map(|(i, p)| Sample {
                px: Point2::new((i % 160) as f64, (i / 160) as f64),
                n: Vector2::new((p.x / p.z) as f64, (p.y / p.z) as f64),
            })
            .collect();
        let pin = TofRays::from_lens(lens_of(&pinhole(&samples)), (160, 120));
        let (rms, _) = pin.disagreement_px(&TofRays::from_lens(truth, (160, 120)));
        assert!(rms > 0.3, "pinhole {rms}");
    }

    #[test]
    fn a_lens_beyond_the_model_is_corrected_from_the_cloud() {
        // A smooth ray field the five-term model cannot follow: the rays
        // of a pinhole bent by a slow sine across the frame.
        let truth = lens([0.0; 5]);
        let mut cloud = plane_cloud(&truth);
        for (i, p) in cloud.points.iter_mut().enumerate() {
            if let Some(p) = p {
                let u = (i % 160) as f32;
                let s = 1.0 + 0.004 * (u / 160.0 * std::f32::consts::TAU).sin();
                p.x *= s;
            }
        }
        let r = fit_rays(&cloud).unwrap();
        assert!(r.rms_px > 0.05, "the model cannot follow it: {}", r.rms_px);
        assert!(r.correction_px() > 0.05);
        // The corrected rays meet the cloud's own rays at sampled pixels.
        let (mut worst, mut n) = (0.0f64, 0);
        for v in (20..100).step_by(7) {
            for u in (20..140).step_by(7) {
                let Some(p) = cloud.points[v * 160 + u] else {
                    continue;
                };
                let p = p.cast::<f64>();
                let ray = r.ray(&Point2::new(u as f64, v as f64));
                let e = (ray.xy() - Vector2::new(p.x / p.z, p.y / p.z)).norm() * 116.0;
                worst = worst.max(e);
                n += 1;
            }
        }
        assert!(n > 100 && worst < r.rms_px * 0.5, "{worst} vs {}", r.rms_px);
    }

    #[test]
    fn too_few_points_is_an_error() {
        let cloud = plane_cloud(&lens([0.0; 5]));
        let empty = TofCloud {
            points: vec![None; cloud.points.len()],
            ..cloud
        };
        assert_eq!(fit_rays(&empty).unwrap_err(), RaysError::TooFewPoints(0));
    }
}
