//! Camera pose from 3D-2D correspondences: Grunert's P3P (the three
//! distances along the rays, from a quartic) inside RANSAC, then
//! Levenberg-Marquardt on the reprojection error in pixels.
//!
//! For the rig, the 3D points are circle centres in the ToF frame and the 2D
//! points their detections in the RGB image, stacked over every board pose:
//! the ToF-to-RGB transform is the same for all of them, and the spread of
//! depths and directions over many poses is what pins it down. A pose that
//! puts any inlier behind the RGB camera (the mirrored solution a planar
//! target invites) is never accepted.

use super::lm::{levenberg_marquardt, LeastSquares};
use super::model::Intrinsics;
use super::zhang::{pose_from_params, pose_params};
use nalgebra::{
    DVector, Isometry3, Matrix3, Matrix4, Point2, Point3, Rotation3, Translation3, UnitQuaternion,
    Vector3,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Coefficients of a polynomial, lowest degree first.
type Poly = Vec<f64>;

fn mul(a: &[f64], b: &[f64]) -> Poly {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

fn add(a: &[f64], b: &[f64], sb: f64) -> Poly {
    (0..a.len().max(b.len()))
        .map(|i| a.get(i).copied().unwrap_or(0.0) + sb * b.get(i).copied().unwrap_or(0.0))
        .collect()
}

fn eval(p: &[f64], x: f64) -> f64 {
    p.iter().rev().fold(0.0, |acc, c| acc * x + c)
}

/// Real roots of a quartic (lowest degree first), from the companion
/// matrix's eigenvalues, each polished by Newton steps.
fn quartic_roots(p: &[f64]) -> Vec<f64> {
    let lead = p[4];
    if lead.abs() < 1e-14 * p.iter().fold(0.0f64, |m, c| m.max(c.abs())) {
        return Vec::new();
    }
    let mut c = Matrix4::zeros();
    for i in 0..3 {
        c[(i + 1, i)] = 1.0;
    }
    for i in 0..4 {
        c[(i, 3)] = -p[i] / lead;
    }
    let dp: Poly = (1..5).map(|i| i as f64 * p[i]).collect();
    c.complex_eigenvalues()
        .iter()
        .filter(|z| z.im.abs() < 1e-6 * (1.0 + z.re.abs()))
        .map(|z| {
            let mut x = z.re;
            for _ in 0..4 {
                let d = eval(&dp, x);
                if d.abs() > 1e-300 {
                    x -= eval(p, x) / d;
                }
            }
            x
        })
        .collect()
}

/// Rigid transform with `camera[i] = R world[i] + t` (Kabsch).
pub fn absolute_orientation(
    world: &[Point3<f64>],
    camera: &[Point3<f64>],
) -> Option<Isometry3<f64>> {
    let n = world.len() as f64;
    let cw = world.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / n;
    let cc = camera.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / n;
    let mut h = Matrix3::zeros();
    for (w, c) in world.iter().zip(camera) {
        h += (w.coords - cw) * (c.coords - cc).transpose();
    }
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut d = Matrix3::identity();
    if (vt.transpose() * u.transpose()).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = vt.transpose() * d * u.transpose();
    let t = cc - r * cw;
    Some(Isometry3::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    ))
}

/// Every pose (world to camera) that puts three world points on three unit
/// bearing vectors, up to four.
pub fn p3p(world: &[Point3<f64>; 3], bearings: &[Vector3<f64>; 3]) -> Vec<Isometry3<f64>> {
    let [p1, p2, p3] = world;
    let [j1, j2, j3] = bearings;
    let a2 = (p2 - p3).norm_squared();
    let b2 = (p1 - p3).norm_squared();
    let c2 = (p1 - p2).norm_squared();
    if a2 < 1e-18 || b2 < 1e-18 || c2 < 1e-18 {
        return Vec::new();
    }
    let (ca, cb, cg) = (j2.dot(j3), j1.dot(j3), j1.dot(j2));
    // With s2 = u s1, s3 = v s1, the law of cosines gives u = N(v) / D(v)
    // and a quartic in v once u is substituted back.
    let k = (a2 - c2) / b2;
    let q: Poly = vec![1.0, -2.0 * cb, 1.0]; // 1 + v^2 - 2 v cos(beta)
    let n_poly: Poly = add(
        &q.iter().map(|x| k * x).collect::<Vec<_>>(),
        &[1.0, 0.0, -1.0],
        1.0,
    );
    let d_poly: Poly = vec![2.0 * cg, -2.0 * ca];
    let one_minus: Poly = add(
        &[1.0],
        &q.iter().map(|x| c2 / b2 * x).collect::<Vec<_>>(),
        -1.0,
    );
    let quartic = add(
        &add(
            &mul(&n_poly, &n_poly),
            &mul(&mul(&n_poly, &d_poly), &[cg]),
            -2.0,
        ),
        &mul(&mul(&d_poly, &d_poly), &one_minus),
        1.0,
    );
    let mut out = Vec::new();
    for v in quartic_roots(&quartic) {
        let d = eval(&d_poly, v);
        if v <= 0.0 || d.abs() < 1e-12 {
            continue;
        }
        let u = eval(&n_poly, v) / d;
        let qv = eval(&q, v);
        if u <= 0.0 || qv <= 0.0 {
            continue;
        }
        let s1 = (b2 / qv).sqrt();
        let cam = [
            Point3::from(j1 * s1),
            Point3::from(j2 * (u * s1)),
            Point3::from(j3 * (v * s1)),
        ];
        if let Some(pose) = absolute_orientation(&world[..], &cam) {
            out.push(pose);
        }
    }
    out
}

#[derive(Clone, Copy, Debug)]
pub struct PnpParams {
    pub iterations: u32,
    /// Inlier reprojection error, pixels.
    pub threshold_px: f64,
    pub seed: u64,
}

impl Default for PnpParams {
    fn default() -> Self {
        PnpParams {
            iterations: 500,
            threshold_px: 6.0,
            seed: 0x9e37,
        }
    }
}

#[derive(Clone, Debug)]
pub struct PnpSolution {
    /// World (here: ToF) frame to camera frame.
    pub pose: Isometry3<f64>,
    pub inliers: Vec<bool>,
    /// RMS reprojection error over the inliers, pixels.
    pub rms_px: f64,
    pub sigma_rotation_deg: f64,
    pub sigma_translation_mm: f64,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PnpError {
    #[error("{0} correspondences; at least 6 are needed for the pose")]
    TooFew(usize),
    #[error("no pose puts at least half of the {0} points within {1} px with every point in front of the camera")]
    NoConsensus(usize, f64),
}

struct Reprojection<'a> {
    k: &'a Intrinsics,
    world: Vec<Point3<f64>>,
    image: Vec<Point2<f64>>,
}

impl LeastSquares for Reprojection<'_> {
    fn residuals(&self, x: &DVector<f64>) -> DVector<f64> {
        let pose = pose_from_params(x.as_slice());
        let mut r = DVector::zeros(2 * self.world.len());
        for (i, (w, m)) in self.world.iter().zip(&self.image).enumerate() {
            let p = self.k.project(&(pose * w)).unwrap_or(Point2::new(1e6, 1e6));
            r[2 * i] = p.x - m.x;
            r[2 * i + 1] = p.y - m.y;
        }
        r
    }
}

fn errors(
    k: &Intrinsics,
    pose: &Isometry3<f64>,
    world: &[Point3<f64>],
    image: &[Point2<f64>],
) -> Vec<f64> {
    world
        .iter()
        .zip(image)
        .map(|(w, m)| {
            let c = pose * w;
            if c.z <= 0.0 {
                return f64::INFINITY;
            }
            k.project(&c).map_or(f64::INFINITY, |p| (p - m).norm())
        })
        .collect()
}

/// RANSAC over P3P, then refinement on the inliers (twice, so points that
/// the refined pose brings in or pushes out are counted right).
pub fn solve_pnp(
    k: &Intrinsics,
    world: &[Point3<f64>],
    image: &[Point2<f64>],
    params: &PnpParams,
) -> Result<PnpSolution, PnpError> {
    let n = world.len();
    if n < 6 || image.len() != n {
        return Err(PnpError::TooFew(n.min(image.len())));
    }
    let bearings: Vec<Vector3<f64>> = image
        .iter()
        .map(|p| {
            let r = k.unproject(p);
            Vector3::new(r.x, r.y, 1.0).normalize()
        })
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let mut best: Option<(usize, f64, Isometry3<f64>)> = None;
    for _ in 0..params.iterations {
        let i = rng.gen_range(0..n);
        let j = rng.gen_range(0..n);
        let l = rng.gen_range(0..n);
        if i == j || j == l || i == l {
            continue;
        }
        for pose in p3p(
            &[world[i], world[j], world[l]],
            &[bearings[i], bearings[j], bearings[l]],
        ) {
            let e = errors(k, &pose, world, image);
            let inl: Vec<f64> = e
                .iter()
                .copied()
                .filter(|v| *v < params.threshold_px)
                .collect();
            let score = inl.iter().map(|v| v * v).sum::<f64>();
            if best
                .as_ref()
                .is_none_or(|b| inl.len() > b.0 || (inl.len() == b.0 && score < b.1))
            {
                best = Some((inl.len(), score, pose));
            }
        }
    }
    let Some((count, _, mut pose)) = best else {
        return Err(PnpError::NoConsensus(n, params.threshold_px));
    };
    if count * 2 < n {
        return Err(PnpError::NoConsensus(n, params.threshold_px));
    }
    let mut sol = None;
    for _ in 0..2 {
        let e = errors(k, &pose, world, image);
        let inliers: Vec<bool> = e.iter().map(|v| *v < params.threshold_px).collect();
        let problem = Reprojection {
            k,
            world: world
                .iter()
                .zip(&inliers)
                .filter(|(_, i)| **i)
                .map(|(w, _)| *w)
                .collect(),
            image: image
                .iter()
                .zip(&inliers)
                .filter(|(_, i)| **i)
                .map(|(m, _)| *m)
                .collect(),
        };
        let s = levenberg_marquardt(
            &problem,
            DVector::from_iterator(6, pose_params(&pose).iter().copied()),
            50,
        );
        pose = pose_from_params(s.x.as_slice());
        sol = Some((s, inliers));
    }
    let (s, _) = sol.expect("refined");
    let e = errors(k, &pose, world, image);
    let inliers: Vec<bool> = e.iter().map(|v| *v < params.threshold_px).collect();
    let used: Vec<f64> = e
        .iter()
        .zip(&inliers)
        .filter(|(_, i)| **i)
        .map(|(v, _)| *v)
        .collect();
    if used.len() * 2 < n {
        return Err(PnpError::NoConsensus(n, params.threshold_px));
    }
    let rms = (used.iter().map(|v| v * v).sum::<f64>() / used.len() as f64).sqrt();
    let sig = s.sigmas();
    Ok(PnpSolution {
        pose,
        inliers,
        rms_px: rms,
        sigma_rotation_deg: (sig[0].powi(2) + sig[1].powi(2) + sig[2].powi(2))
            .sqrt()
            .to_degrees(),
        sigma_translation_mm: (sig[3].powi(2) + sig[4].powi(2) + sig[5].powi(2)).sqrt() * 1000.0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::model::Distortion;

    fn intr() -> Intrinsics {
        Intrinsics {
            k: Matrix3::new(1740.0, 0.0, 1024.0, 0.0, 1740.0, 768.0, 0.0, 0.0, 1.0),
            dist: Distortion::from_array([-0.1, 0.03, 0.0, 0.0, 0.0]),
        }
    }

    fn rig() -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(0.012, 0.064, -0.005),
            UnitQuaternion::from_euler_angles(0.012, -0.008, 0.004),
        )
    }

    /// Board-like points at several depths, in the ToF frame.
    fn world() -> Vec<Point3<f64>> {
        (0..120)
            .map(|i| {
                let a = i as f64;
                Point3::new(
                    (a * 0.37).sin() * 1.2,
                    (a * 0.23).cos() * 0.9,
                    2.0 + (a * 0.11).sin().abs() * 3.0,
                )
            })
            .collect()
    }

    #[test]
    fn p3p_returns_the_true_pose_among_its_solutions() {
        let w = world();
        let truth = rig();
        let pts = [w[3], w[40], w[77]];
        let bear = pts.map(|p| (truth * p).coords.normalize());
        let sols = p3p(&pts, &bear);
        assert!(!sols.is_empty() && sols.len() <= 4);
        let best = sols
            .iter()
            .map(|s| {
                (
                    s.rotation.angle_to(&truth.rotation),
                    (s.translation.vector - truth.translation.vector).norm(),
                )
            })
            .fold((f64::MAX, f64::MAX), |a, b| {
                if b.0 + b.1 < a.0 + a.1 {
                    b
                } else {
                    a
                }
            });
        assert!(best.0 < 1e-8 && best.1 < 1e-8, "{best:?} of {}", sols.len());
    }

    #[test]
    fn ransac_survives_30_percent_outliers() {
        let k = intr();
        let truth = rig();
        let w = world();
        let mut img: Vec<Point2<f64>> =
            w.iter().map(|p| k.project(&(truth * p)).unwrap()).collect();
        for (i, m) in img.iter_mut().enumerate() {
            if i % 10 < 3 {
                *m += nalgebra::Vector2::new(40.0 + i as f64, -25.0);
            } else {
                *m += nalgebra::Vector2::new(
                    0.2 * ((i * 7) % 5) as f64 - 0.4,
                    0.1 * ((i * 3) % 7) as f64 - 0.3,
                );
            }
        }
        let s = solve_pnp(&k, &w, &img, &PnpParams::default()).unwrap();
        let rot = s.pose.rotation.angle_to(&truth.rotation).to_degrees();
        let dt = (s.pose.translation.vector - truth.translation.vector).norm() * 1000.0;
        assert!(
            rot < 0.02 && dt < 2.0,
            "rotation {rot} deg, translation {dt} mm"
        );
        assert_eq!(s.inliers.iter().filter(|i| !**i).count(), 36);
    }

    #[test]
    fn mirrored_pose_behind_the_camera_is_rejected() {
        let k = intr();
        // One flat board: a planar target admits a second, mirrored pose
        // with every point behind the camera on the same rays.
        let board = Isometry3::from_parts(
            Translation3::new(-0.2, -0.1, 2.5),
            UnitQuaternion::from_euler_angles(0.3, -0.2, 0.1),
        );
        let w: Vec<Point3<f64>> = (0..35)
            .map(|i| board * Point3::new((i % 7) as f64 * 0.06, (i / 7) as f64 * 0.06, 0.0))
            .collect();
        let truth = rig();
        let img: Vec<Point2<f64>> = w.iter().map(|p| k.project(&(truth * p)).unwrap()).collect();
        let full = truth * board;
        let flip = full.rotation.to_rotation_matrix().into_inner()
            * Matrix3::from_diagonal(&Vector3::new(-1.0, -1.0, 1.0));
        let mirrored = Isometry3::from_parts(
            Translation3::from(-full.translation.vector),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(flip)),
        ) * board.inverse();
        for p in &w {
            let (a, b) = (truth * p, mirrored * p);
            assert!((a.coords + b.coords).norm() < 1e-9, "not the mirrored pose");
        }
        assert!(errors(&k, &mirrored, &w, &img)
            .iter()
            .all(|v| v.is_infinite()));
        let s = solve_pnp(&k, &w, &img, &PnpParams::default()).unwrap();
        assert!(w.iter().all(|p| (s.pose * p).z > 0.0));
        assert!(s.pose.rotation.angle_to(&truth.rotation) < 1e-6);
    }
}
