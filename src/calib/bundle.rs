//! The joint refinement of both cameras: RGB intrinsics, the ToF-to-RGB
//! pose and every board's pose, fitted at once to what each camera saw.
//!
//! Zhang's method sees each board alone, so the RGB principal point rests
//! on how much each plate is tilted, and is uncertain by most of a pixel
//! from fifteen views; the stacked PnP then bends the rig pose to match.
//! The ToF camera, however, measures every board in one frame, in metres,
//! so the boards together form one 3D target spanning metres of depth. Here
//! each board's pose lives in the ToF frame: the RGB circles must reproject
//! through the rig pose (pixels), and the ToF circle centres must lie where
//! the board puts them (metres). Each term is weighted by its own scatter,
//! measured from the starting solution, so neither camera is trusted more
//! than its noise allows; along the board's normal, where every ToF centre
//! lies on one fitted plane, by how sure that plane fit is.

use super::lm::{levenberg_marquardt, LeastSquares};
use super::model::Intrinsics;
use super::zhang::{intrinsics_from, pose_from_params, pose_params};
use crate::plane::axes as plane_axes;
use nalgebra::{DVector, Isometry3, Point2, Point3, Vector3};

/// One board view as both cameras saw it.
#[derive(Clone, Debug)]
pub struct BundleView {
    /// RGB circle centres (bias-corrected), board order.
    pub rgb: Vec<Point2<f64>>,
    /// ToF circle centres in the ToF frame, in the same order; `None` for
    /// a circle left out (an outlier of the pose, or a view without ToF).
    pub tof: Vec<Option<Point3<f64>>>,
    /// The board plane's normal as the ToF camera measured it: the ToF
    /// centres are far surer along it (a plane fitted to hundreds of
    /// points) than across it (a circle's centroid in a 640x480 image).
    pub tof_normal: Vector3<f64>,
    /// One standard deviation of the board plane's offset along its
    /// normal, from the plane fit (its scatter over the root of its point
    /// count). Every centre lies on that one plane, so their scatter along
    /// the normal says nothing of how sure the plane is.
    pub tof_plane_sigma_m: f64,
    /// Board frame to RGB frame, to start from.
    pub board_to_rgb: Isometry3<f64>,
}

/// The refined rig.
#[derive(Clone, Debug)]
pub struct Bundle {
    pub intrinsics: Intrinsics,
    pub tof_to_rgb: Isometry3<f64>,
    /// RMS of the RGB residuals (pixels) and of the ToF residuals (metres).
    pub rgb_rms_px: f64,
    pub tof_rms_m: f64,
    /// One standard deviation of fx, fy, cx, cy (pixels), of the rig
    /// rotation (degrees) and translation (millimetres).
    pub sigma_k: [f64; 4],
    /// One standard deviation of k1, k2, p1, p2, k3 (k3's 0 when it was
    /// held at 0).
    pub sigma_dist: [f64; 5],
    /// k3's sigma as if every residual were independent (0 when held at
    /// 0): what `zhang::K3::Auto`'s bound was set against, and still reads.
    pub sigma_k3_white: f64,
    pub sigma_rotation_deg: f64,
    pub sigma_translation_mm: f64,
    /// Each view's board pose, board frame to ToF frame, in `views` order.
    pub boards_to_tof: Vec<Isometry3<f64>>,
}

/// One circle's residual and the view it belongs to.
type Residual<const N: usize> = (usize, [f64; N]);

struct Joint<'a> {
    object: &'a [Point3<f64>],
    views: &'a [BundleView],
    /// Intrinsic parameters: 8, or 9 with k3.
    ni: usize,
    /// Residual weights per view: 1 / scatter, the ToF's along and across
    /// the board's normal (a far board's centres scatter more).
    w_rgb: Vec<f64>,
    w_normal: Vec<f64>,
    w_across: Vec<f64>,
}

impl Joint<'_> {
    fn rows(&self) -> usize {
        self.views
            .iter()
            .map(|v| 2 * v.rgb.len() + 3 * v.tof.iter().flatten().count())
            .sum()
    }

    /// Unweighted residuals: RGB in pixels; ToF in metres, along the
    /// normal and across it (two in-plane axes), per circle.
    fn raw(&self, x: &DVector<f64>) -> (Vec<Residual<2>>, Vec<Residual<3>>) {
        let x = x.as_slice();
        let k = intrinsics_from(&x[..self.ni]);
        let rig = pose_from_params(&x[self.ni..self.ni + 6]);
        let (mut rgb, mut tof) = (Vec::new(), Vec::new());
        for (v, view) in self.views.iter().enumerate() {
            let o = self.ni + 6 + 6 * v;
            let board = pose_from_params(&x[o..o + 6]);
            let to_rgb = rig * board;
            for (p, m) in self.object.iter().zip(&view.rgb) {
                let q = k.project(&(to_rgb * p)).unwrap_or(Point2::new(1e6, 1e6));
                rgb.push((v, [q.x - m.x, q.y - m.y]));
            }
            let n = view.tof_normal;
            let (a, b) = plane_axes(&n);
            for (p, t) in self.object.iter().zip(&view.tof) {
                if let Some(t) = t {
                    let e = board * p - t;
                    tof.push((v, [n.dot(&e), a.dot(&e), b.dot(&e)]));
                }
            }
        }
        (rgb, tof)
    }
}

impl LeastSquares for Joint<'_> {
    fn residuals(&self, x: &DVector<f64>) -> DVector<f64> {
        let (rgb, tof) = self.raw(x);
        let mut r = DVector::zeros(self.rows());
        for (i, (v, e)) in rgb.iter().enumerate() {
            r[2 * i] = e[0] * self.w_rgb[*v];
            r[2 * i + 1] = e[1] * self.w_rgb[*v];
        }
        for (i, (v, e)) in tof.iter().enumerate() {
            let o = 2 * rgb.len() + 3 * i;
            r[o] = e[0] * self.w_normal[*v];
            r[o + 1] = e[1] * self.w_across[*v];
            r[o + 2] = e[2] * self.w_across[*v];
        }
        r
    }
}

/// Independent figures one view's ToF circle centres carry across the
/// board: they are smoothed onto one homography of the board
/// (`calib::tof`), eight parameters, however many circles there are.
const TOF_VIEW_DOF: f64 = 8.0;

impl Joint<'_> {
    /// One standard deviation per parameter, counting each view's ToF
    /// centres across the board as `TOF_VIEW_DOF` figures rather than two
    /// per circle. Their residuals are as correlated as the homography
    /// makes them, so the fit's own covariance, which takes every residual
    /// as independent, read two to three times too sure on simulated rigs
    /// (errors over sigmas of the principal point, 29 recordings: RMS 2.1-
    /// 2.5). The estimate keeps its weights; its covariance is the sandwich
    /// A^-1 B A^-1, with B counting each across residual's variance
    /// 2n / `TOF_VIEW_DOF` times over a view of n centres. `None` when the
    /// problem does not constrain the parameters.
    fn sigmas_with_view_dof(&self, fit: &super::lm::Solution) -> Option<Vec<f64>> {
        let dof = fit.residuals.len() as f64 - fit.x.len() as f64;
        if dof <= 0.0 {
            return None;
        }
        let rgb_rows: usize = self.views.iter().map(|v| 2 * v.rgb.len()).sum();
        let j = self.jacobian(&fit.x);
        let mut inflated = j.clone();
        let mut row = rgb_rows;
        for v in self.views {
            let n = v.tof.iter().flatten().count();
            let share = (2.0 * n as f64 / TOF_VIEW_DOF).max(1.0);
            for _ in 0..n {
                // Normal, then the two across the board.
                inflated.row_mut(row + 1).scale_mut(share);
                inflated.row_mut(row + 2).scale_mut(share);
                row += 3;
            }
        }
        let a_inv = (j.transpose() * &j).try_inverse()?;
        let cov = &a_inv * (j.transpose() * inflated) * &a_inv * (fit.cost() / dof);
        Some(
            (0..fit.x.len())
                .map(|i| cov[(i, i)].max(0.0).sqrt())
                .collect(),
        )
    }
}

fn rms(v: &[f64], per: usize) -> f64 {
    let n = (v.len() / per).max(1) as f64;
    (v.iter().map(|e| e * e).sum::<f64>() / n).sqrt()
}

/// Refines intrinsics (`k3` estimated when `with_k3`) and the rig from
/// the starting values. The boards start at `tof_to_rgb^-1 * board_to_rgb`.
pub fn refine(
    object: &[Point3<f64>],
    views: &[BundleView],
    start: &Intrinsics,
    tof_to_rgb: &Isometry3<f64>,
    with_k3: bool,
) -> Bundle {
    let ni = if with_k3 { 9 } else { 8 };
    let k = start.k;
    let d = start.dist.to_array();
    let mut x0 = vec![k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)]];
    x0.extend_from_slice(&d[..ni - 4]);
    x0.extend(pose_params(tof_to_rgb).iter());
    let to_tof = tof_to_rgb.inverse();
    for v in views {
        x0.extend(pose_params(&(to_tof * v.board_to_rgb)).iter());
    }
    let mut x = DVector::from_vec(x0);
    let mut joint = Joint {
        object,
        views,
        ni,
        w_rgb: vec![1.0; views.len()],
        // The plane's own sureness, spread over the view's centres so that
        // their sum weighs the plane's offset by it.
        w_normal: views
            .iter()
            .map(|v| {
                let n = v.tof.iter().flatten().count().max(1) as f64;
                1.0 / (v.tof_plane_sigma_m.max(1e-6) * n.sqrt())
            })
            .collect(),
        w_across: vec![1.0; views.len()],
    };
    // Weights from the scatter each camera shows at the current solution,
    // twice: the start's ToF residuals carry the start's rig error.
    for _ in 0..2 {
        let (rgb, tof) = joint.raw(&x);
        for v in 0..views.len() {
            let px: Vec<f64> = rgb.iter().filter(|e| e.0 == v).flat_map(|e| e.1).collect();
            let across: Vec<f64> = tof
                .iter()
                .filter(|e| e.0 == v)
                .flat_map(|e| [e.1[1], e.1[2]])
                .collect();
            joint.w_rgb[v] = 1.0 / rms(&px, 1).max(0.003);
            joint.w_across[v] = 1.0 / rms(&across, 1).max(3e-5);
        }
        x = levenberg_marquardt(&joint, x, 50).x;
    }
    let fit = levenberg_marquardt(&joint, x, 5);
    let (rgb, tof) = joint.raw(&fit.x);
    let white = fit.sigmas();
    let sig = joint
        .sigmas_with_view_dof(&fit)
        .unwrap_or_else(|| white.clone());
    let s = |i: usize| sig[i];
    Bundle {
        sigma_k3_white: if with_k3 { white[8] } else { 0.0 },
        intrinsics: intrinsics_from(&fit.x.as_slice()[..ni]),
        tof_to_rgb: pose_from_params(&fit.x.as_slice()[ni..ni + 6]),
        rgb_rms_px: rms(&rgb.iter().flat_map(|e| e.1).collect::<Vec<_>>(), 2),
        tof_rms_m: rms(&tof.iter().flat_map(|e| e.1).collect::<Vec<_>>(), 3),
        sigma_k: [s(0), s(1), s(2), s(3)],
        sigma_dist: [s(4), s(5), s(6), s(7), if with_k3 { s(8) } else { 0.0 }],
        sigma_rotation_deg: (s(ni).powi(2) + s(ni + 1).powi(2) + s(ni + 2).powi(2))
            .sqrt()
            .to_degrees(),
        sigma_translation_mm: (s(ni + 3).powi(2) + s(ni + 4).powi(2) + s(ni + 5).powi(2)).sqrt()
            * 1000.0,
        boards_to_tof: (0..views.len())
            .map(|v| pose_from_params(&fit.x.as_slice()[ni + 6 + 6 * v..ni + 12 + 6 * v]))
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::model::Distortion;
    use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion};

    /// A rig, a 7x5 board and eight views of it, both cameras exact.
    fn synthetic() -> (
        Intrinsics,
        Isometry3<f64>,
        Vec<Point3<f64>>,
        Vec<BundleView>,
    ) {
        let truth = Intrinsics {
            k: Matrix3::new(1740.0, 0.0, 1030.0, 0.0, 1741.0, 760.0, 0.0, 0.0, 1.0),
            dist: Distortion::from_array([-0.12, 0.05, 0.0003, -0.0002, 0.0]),
        };
        let rig = Isometry3::from_parts(
            Translation3::new(0.002, 0.061, -0.003),
            UnitQuaternion::from_euler_angles(0.004, -0.01, 0.006),
        );
        let object: Vec<Point3<f64>> = (0..5)
            .flat_map(|i| (0..7).map(move |j| Point3::new(j as f64 * 0.06, i as f64 * 0.06, 0.0)))
            .collect();
        let views: Vec<BundleView> = (0..8)
            .map(|v| {
                let f = v as f64;
                let board_to_rgb = Isometry3::from_parts(
                    Translation3::new(-0.4 + 0.1 * f, 0.3 - 0.08 * f, 1.6 + 0.35 * f),
                    UnitQuaternion::from_rotation_matrix(&Rotation3::from_euler_angles(
                        0.5 * (f * 1.3).sin(),
                        0.5 * (f * 0.7).cos(),
                        0.2 * f,
                    )),
                );
                let to_tof = rig.inverse() * board_to_rgb;
                BundleView {
                    rgb: object
                        .iter()
                        .map(|p| truth.project(&(board_to_rgb * p)).unwrap())
                        .collect(),
                    tof: object.iter().map(|p| Some(to_tof * p)).collect(),
                    tof_normal: to_tof.rotation * Vector3::z(),
                    tof_plane_sigma_m: 1e-5,
                    board_to_rgb,
                }
            })
            .collect();
        (truth, rig, object, views)
    }

    #[test]
    fn a_wrong_start_is_pulled_to_the_true_rig_by_both_cameras() {
        let (truth, rig, object, views) = synthetic();
        let mut start = truth;
        start.k[(0, 2)] += 3.0;
        start.k[(0, 0)] += 4.0;
        let start_rig = Translation3::new(0.003, 0.0, 0.002) * rig;
        let b = refine(&object, &views, &start, &start_rig, false);
        let k = b.intrinsics.k;
        assert!((k[(0, 2)] - 1030.0).abs() < 0.01, "{k}");
        assert!((k[(0, 0)] - 1740.0).abs() < 0.01, "{k}");
        let dt = (b.tof_to_rgb.translation.vector - rig.translation.vector).norm();
        assert!(dt < 1e-5, "rig translation off by {dt} m");
        assert!(b.rgb_rms_px < 1e-3 && b.tof_rms_m < 1e-6, "{b:?}");
    }

    #[test]
    fn sigmas_match_the_scatter_when_each_boards_tof_centres_err_together() {
        use rand::{Rng, SeedableRng};
        let (truth, rig, object, clean) = synthetic();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(28);
        let mut gauss = |s: f64| {
            let (u, v): (f64, f64) = (rng.gen_range(1e-12..1.0), rng.gen());
            s * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        };
        // Per draw: the RGB centres with independent noise; each board's
        // ToF centres off by one small homography of the board (to first
        // order), as the fit that smooths them leaves them, and a little
        // noise.
        let (mut z_cx, mut z_rot) = (Vec::new(), Vec::new());
        for _ in 0..30 {
            let views: Vec<BundleView> = clean
                .iter()
                .map(|v| {
                    let (a, b) = plane_axes(&v.tof_normal);
                    let shift = a * gauss(2e-4) + b * gauss(2e-4);
                    let m = [gauss(1.5e-3), gauss(1.5e-3), gauss(1.5e-3), gauss(1.5e-3)];
                    // A homography's two perspective terms, per metre.
                    let (g, h) = (gauss(8e-3), gauss(8e-3));
                    let centre = v
                        .tof
                        .iter()
                        .flatten()
                        .fold(Vector3::zeros(), |s, p| s + p.coords)
                        / v.tof.len() as f64;
                    BundleView {
                        rgb: v
                            .rgb
                            .iter()
                            .map(|p| p + nalgebra::Vector2::new(gauss(0.03), gauss(0.03)))
                            .collect(),
                        tof: v
                            .tof
                            .iter()
                            .map(|p| {
                                p.map(|p| {
                                    let d = p.coords - centre;
                                    let (x, y) = (a.dot(&d), b.dot(&d));
                                    let w = g * x + h * y;
                                    p + shift
                                        + a * (m[0] * x + m[1] * y + w * x + gauss(2e-5))
                                        + b * (m[2] * x + m[3] * y + w * y + gauss(2e-5))
                                })
                            })
                            .collect(),
                        ..v.clone()
                    }
                })
                .collect();
            let b = refine(&object, &views, &truth, &rig, false);
            z_cx.push((b.intrinsics.k[(0, 2)] - 1030.0) / b.sigma_k[2]);
            let rot = (b.tof_to_rgb.rotation * rig.rotation.inverse())
                .angle()
                .to_degrees();
            z_rot.push(rot / b.sigma_rotation_deg / 3f64.sqrt());
        }
        let rms = |z: &[f64]| (z.iter().map(|z| z * z).sum::<f64>() / z.len() as f64).sqrt();
        let (cx, rot) = (rms(&z_cx), rms(&z_rot));
        // Counted as independent residuals, the 35 centres of a view read
        // the principal point twice too sure here (error / sigma RMS 2.1).
        assert!((0.6..1.6).contains(&cx), "cx error / sigma RMS {cx:.2}");
        assert!(
            (0.4..1.6).contains(&rot),
            "rotation error / sigma RMS {rot:.2}"
        );
    }
}
