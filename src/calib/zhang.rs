//! RGB intrinsics by Zhang's method (Zhang 2000): one homography per view of
//! the planar board, a closed-form K from their orthogonality constraints
//! (zero skew, as OpenCV assumes), each view's pose from K and its
//! homography, then Levenberg-Marquardt over K, OpenCV's distortion
//! (k1, k2, p1, p2, k3) and every pose, minimising the reprojection error.
//!
//! The result carries what a technician needs to judge it: the RMS error,
//! each view's error, and each parameter's standard deviation. A small RMS
//! with a large sigma on fx is a set of views that does not pin the focal
//! length down (too few tilted views), and `warnings` says so.

use super::homography::{homography, Homography};
use super::lm::{difference_columns, levenberg_marquardt, step_for, LeastSquares, Solution};
use super::model::{circle_centroid_bias, Distortion, Intrinsics};
use nalgebra::{
    DMatrix, DVector, Isometry3, Matrix3, Point2, Point3, Rotation3, Translation3, UnitQuaternion,
    Vector3, Vector6,
};

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum IntrinsicsError {
    #[error("{0} usable views; at least 3 views of the board are needed (more, tilted in different directions, make a better calibration)")]
    TooFewViews(usize),
    #[error("the views do not determine the focal length (the board is seen nearly face-on in every view, or the views are alike): record views tilted 20-40 degrees in different directions")]
    Degenerate,
}

/// 1-sigma uncertainties of the intrinsics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IntrinsicSigmas {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub dist: [f64; 5],
}

#[derive(Clone, Debug)]
pub struct IntrinsicsEstimate {
    pub intrinsics: Intrinsics,
    /// Board frame to camera frame, per view (`None` for rejected views).
    pub poses: Vec<Option<Isometry3<f64>>>,
    /// Over all points of the views used: sqrt(mean squared pixel distance).
    pub rms_px: f64,
    pub view_rms_px: Vec<Option<f64>>,
    /// Reprojected circle centres per view (for the report's pictures).
    pub reprojected: Vec<Option<Vec<Point2<f64>>>>,
    /// The detections with the perspective bias of circle centroids
    /// removed: where the circle centres themselves are seen (what PnP uses).
    pub corrected: Vec<Option<Vec<Point2<f64>>>>,
    pub sigma: IntrinsicSigmas,
    pub points_used: usize,
    pub warnings: Vec<String>,
}

/// 6 pose parameters: rotation vector, translation.
pub fn pose_params(p: &Isometry3<f64>) -> Vector6<f64> {
    let r = p.rotation.scaled_axis();
    let t = p.translation.vector;
    Vector6::new(r.x, r.y, r.z, t.x, t.y, t.z)
}

pub fn pose_from_params(v: &[f64]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(v[3], v[4], v[5]),
        UnitQuaternion::from_scaled_axis(Vector3::new(v[0], v[1], v[2])),
    )
}

/// Intrinsics from the first parameters: fx, fy, cx, cy, k1, k2, p1, p2
/// and, when estimated, k3 (`v.len()` says which).
pub(crate) fn intrinsics_from(v: &[f64]) -> Intrinsics {
    Intrinsics {
        k: super::model::camera_matrix(v[0], v[1], v[2], v[3]),
        dist: Distortion::from_array([v[4], v[5], v[6], v[7], v.get(8).copied().unwrap_or(0.0)]),
    }
}

/// Which distortion terms are estimated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum K3 {
    /// k3 = 0. When the board never reaches the image corners a free k3
    /// trades against k2 and bends the edges of the image.
    Fixed,
    /// Estimated, as OpenCV's calibrateCamera does by default. Lenses have
    /// one (the simulator's within +-0.02, an independent renderer's
    /// -0.011), and fixing it at 0 put the simulated overlay 2-3 times
    /// further off where the views pin it down.
    Estimated,
    /// Estimated, unless the views leave it looser than lenses of this kind
    /// differ (`K3_SPREAD`): then fixed at 0, and a warning says so. The
    /// default: on site-quality recordings (far boards, empty corners) the
    /// free k3 landed 4 sigma from the truth and put the overlay at
    /// 0.47-0.90 px, fixing it at 0.07-0.11 px.
    #[default]
    Auto,
}

/// How far k3 differs between lenses of the Triton's kind: the prior an
/// estimate has to beat. The simulator draws it within +-0.02 (RMS 0.012);
/// an independent renderer used -0.011. An estimate more uncertain than
/// this says less about the lens than "about 0" does.
pub const K3_SPREAD: f64 = 0.01;

impl K3 {
    /// Whether the first fit estimates k3 (`Auto` decides after it).
    pub fn estimated_first(self) -> bool {
        self != K3::Fixed
    }

    /// Whether `Auto` falls back to k3 = 0 after a fit that left it at
    /// `sigma_k3` (a NaN sigma, an unconstrained k3, falls back too); the
    /// warning that says so. The joint fit passes k3's sigma as if every
    /// residual were independent (`Bundle::sigma_k3_white`): the figure
    /// `K3_SPREAD` was set against. Its reported sigma counts each ToF
    /// board as the eight figures it carries and is 1.2-1.7 times larger;
    /// against that, S of docs/performance.md falls back where its
    /// estimate was right (overlay 0.08 -> 0.31 px).
    pub fn fallback(self, sigma_k3: f64) -> Option<String> {
        let loose = sigma_k3.is_nan() || sigma_k3 > K3_SPREAD;
        (self == K3::Auto && loose).then(|| {
            format!(
                "k3 fixed at 0: the views leave it loose (+- {sigma_k3:.4}, more than lenses of this kind differ, {K3_SPREAD}); record views with the board in every corner to estimate it, or force it with --k3 estimated"
            )
        })
    }
}

fn project_or_far(k: &Intrinsics, p: &Point3<f64>) -> Point2<f64> {
    // A point behind the camera during a bad step: a large residual makes
    // LM reject the step instead of stopping on a NaN.
    k.project(p).unwrap_or(Point2::new(1e6, 1e6))
}

struct Problem<'a> {
    object: &'a [Point3<f64>],
    views: Vec<Vec<Point2<f64>>>,
    /// Intrinsic parameters in the vector: 8, or 9 with k3.
    ni: usize,
}

impl Problem<'_> {
    fn view_residuals(&self, k: &Intrinsics, pose: &Isometry3<f64>, v: usize, out: &mut [f64]) {
        for (i, (o, m)) in self.object.iter().zip(&self.views[v]).enumerate() {
            let p = project_or_far(k, &(pose * o));
            out[2 * i] = p.x - m.x;
            out[2 * i + 1] = p.y - m.y;
        }
    }

    fn rows(&self) -> usize {
        2 * self.object.len() * self.views.len()
    }
}

impl LeastSquares for Problem<'_> {
    fn residuals(&self, x: &DVector<f64>) -> DVector<f64> {
        let ni = self.ni;
        let k = intrinsics_from(&x.as_slice()[..ni]);
        let n = 2 * self.object.len();
        let mut r = DVector::zeros(self.rows());
        for v in 0..self.views.len() {
            let pose = pose_from_params(&x.as_slice()[ni + 6 * v..ni + 6 + 6 * v]);
            self.view_residuals(&k, &pose, v, &mut r.as_mut_slice()[v * n..(v + 1) * n]);
        }
        r
    }

    /// Central differences, block by block: a view's pose moves only that
    /// view's residuals, which makes this about six times cheaper than the
    /// dense default for 15 views.
    fn jacobian(&self, x: &DVector<f64>) -> DMatrix<f64> {
        let n = 2 * self.object.len();
        let mut j = DMatrix::zeros(self.rows(), x.len());
        let ni = self.ni;
        difference_columns(self, x, 0..ni, &mut j);
        let k = intrinsics_from(&x.as_slice()[..ni]);
        let (mut rp, mut rm) = (vec![0.0; n], vec![0.0; n]);
        for v in 0..self.views.len() {
            let base = ni + 6 * v;
            let mut p: Vec<f64> = x.as_slice()[base..base + 6].to_vec();
            for c in 0..6 {
                let h = step_for(p[c]);
                let orig = p[c];
                p[c] = orig + h;
                self.view_residuals(&k, &pose_from_params(&p), v, &mut rp);
                p[c] = orig - h;
                self.view_residuals(&k, &pose_from_params(&p), v, &mut rm);
                p[c] = orig;
                for r in 0..n {
                    j[(v * n + r, base + c)] = (rp[r] - rm[r]) / (2.0 * h);
                }
            }
        }
        j
    }
}

/// Zhang's v_ij vector of a homography's columns i and j.
fn v_ij(h: &Matrix3<f64>, i: usize, j: usize) -> [f64; 6] {
    let (a, b) = (h.column(i), h.column(j));
    [
        a[0] * b[0],
        a[0] * b[1] + a[1] * b[0],
        a[1] * b[1],
        a[2] * b[0] + a[0] * b[2],
        a[2] * b[1] + a[1] * b[2],
        a[2] * b[2],
    ]
}

/// Closed-form K (zero skew) from homographies expressed in coordinates
/// pre-normalised by `k0`, so the linear system is well conditioned.
fn closed_form(hs: &[Matrix3<f64>]) -> Option<Matrix3<f64>> {
    let mut v = DMatrix::zeros(2 * hs.len() + 1, 6);
    for (k, h) in hs.iter().enumerate() {
        let (v12, v11, v22) = (v_ij(h, 0, 1), v_ij(h, 0, 0), v_ij(h, 1, 1));
        for c in 0..6 {
            v[(2 * k, c)] = v12[c];
            v[(2 * k + 1, c)] = v11[c] - v22[c];
        }
    }
    // Zero skew: B12 = 0.
    v[(2 * hs.len(), 1)] = 1.0;
    let b = super::homography::smallest_right_singular(&v)?;
    let b = if b[0] < 0.0 { -b } else { b };
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    if den <= 0.0 || b11 <= 0.0 {
        return None;
    }
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    if lambda / b11 <= 0.0 {
        return None;
    }
    let alpha = (lambda / b11).sqrt();
    let beta = (lambda * b11 / den).sqrt();
    let u0 = -b13 * alpha * alpha / lambda;
    let k = Matrix3::new(alpha, 0.0, u0, 0.0, beta, v0, 0.0, 0.0, 1.0);
    k.iter().all(|x| x.is_finite()).then_some(k)
}

/// K with a known principal point: each homography gives two equations in
/// 1/fx^2 and 1/fy^2. The fallback for view sets too weak for the full form.
fn known_centre(hs: &[Matrix3<f64>]) -> Option<Matrix3<f64>> {
    let mut a = DMatrix::zeros(2 * hs.len(), 2);
    let mut rhs = DVector::zeros(2 * hs.len());
    for (k, h) in hs.iter().enumerate() {
        let (p, q) = (h.column(0), h.column(1));
        // h1^T B h2 = 0 and h1^T B h1 = h2^T B h2 with B = diag(1/fx^2, 1/fy^2, 1).
        a[(2 * k, 0)] = p[0] * q[0];
        a[(2 * k, 1)] = p[1] * q[1];
        rhs[2 * k] = -p[2] * q[2];
        a[(2 * k + 1, 0)] = p[0] * p[0] - q[0] * q[0];
        a[(2 * k + 1, 1)] = p[1] * p[1] - q[1] * q[1];
        rhs[2 * k + 1] = -(p[2] * p[2] - q[2] * q[2]);
    }
    let x = a.svd(true, true).solve(&rhs, 1e-12).ok()?;
    if x[0] <= 0.0 || x[1] <= 0.0 {
        return None;
    }
    Some(Matrix3::new(
        1.0 / x[0].sqrt(),
        0.0,
        0.0,
        0.0,
        1.0 / x[1].sqrt(),
        0.0,
        0.0,
        0.0,
        1.0,
    ))
}

/// Board-to-camera pose from K and the board's homography.
pub fn pose_from_homography(k: &Matrix3<f64>, h: &Homography) -> Option<Isometry3<f64>> {
    let m = k.try_inverse()? * h.matrix();
    let (c0, c1, c2) = (m.column(0), m.column(1), m.column(2));
    let s = 1.0 / c0.norm();
    // The board is in front of the camera: t_z > 0.
    let s = if c2[2] * s < 0.0 { -s } else { s };
    let r1 = c0 * s;
    let r2 = c1 * s;
    let r3 = r1.cross(&r2);
    let approx = Matrix3::from_columns(&[r1, r2, r3]);
    // Nearest rotation (the columns are orthogonal only up to noise).
    let svd = approx.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut r = u * vt;
    if r.determinant() < 0.0 {
        r = -r;
    }
    let t = c2 * s;
    Some(Isometry3::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    ))
}

/// Calibrates from views of a planar board: `object` are the circle centres
/// on the board (metres), `views[v]` their detected pixels, `None` where the
/// board was not found. Views whose error is far above the others (a wrong
/// detection) are dropped and named in the warnings.
///
/// With `circle_radius_m`, the detections are corrected for the centroid
/// bias: a circle seen in perspective (and through the lens) is an ellipse
/// whose centroid is not the image of the circle's centre. The bias is
/// computed from the current estimate and the solve repeated (Heikkila's
/// correction); without it fx and the principal point drift by a pixel or
/// more on boards that fill much of the view.
pub fn calibrate_intrinsics(
    object: &[Point2<f64>],
    views: &[Option<Vec<Point2<f64>>>],
    image_size: (u32, u32),
    circle_radius_m: Option<f64>,
    k3: K3,
) -> Result<IntrinsicsEstimate, IntrinsicsError> {
    let first = fit_dropping_outliers(
        object,
        views,
        image_size,
        circle_radius_m,
        k3.estimated_first(),
    )?;
    match k3.fallback(first.sigma.dist[4]) {
        Some(why) => {
            let mut est = fit_dropping_outliers(object, views, image_size, circle_radius_m, false)?;
            est.warnings.push(why);
            Ok(est)
        }
        None => Ok(first),
    }
}

/// One fit, repeated without the worst view while that view is far off
/// the others.
fn fit_dropping_outliers(
    object: &[Point2<f64>],
    views: &[Option<Vec<Point2<f64>>>],
    image_size: (u32, u32),
    circle_radius_m: Option<f64>,
    estimate_k3: bool,
) -> Result<IntrinsicsEstimate, IntrinsicsError> {
    let mut used: Vec<bool> = views.iter().map(|v| v.is_some()).collect();
    let mut warnings = Vec::new();
    loop {
        let est = solve(
            object,
            views,
            &used,
            image_size,
            circle_radius_m,
            estimate_k3,
        )?;
        let mut errs: Vec<f64> = est.view_rms_px.iter().flatten().copied().collect();
        errs.sort_by(f64::total_cmp);
        let median = errs[errs.len() / 2];
        let worst = est
            .view_rms_px
            .iter()
            .enumerate()
            .filter_map(|(i, e)| e.map(|e| (i, e)))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        match worst {
            Some((i, e)) if e > 5.0 * median.max(0.1) && errs.len() > 3 => {
                warnings.push(format!(
                    "view {i} dropped: its error {e:.2} px is far above the median {median:.2} px (wrong detection or motion blur)"
                ));
                used[i] = false;
            }
            _ => {
                let mut est = est;
                est.warnings.splice(0..0, warnings);
                return Ok(est);
            }
        }
    }
}

/// Where the centroid of circle `centre` (radius `r`, on the board) lands,
/// minus where its centre lands.
fn centroid_bias(
    k: &Intrinsics,
    pose: &Isometry3<f64>,
    centre: &Point3<f64>,
    r: f64,
) -> nalgebra::Vector2<f64> {
    let (u, v) = (
        pose.rotation * nalgebra::Vector3::x(),
        pose.rotation * nalgebra::Vector3::y(),
    );
    circle_centroid_bias(&|p| project_or_far(k, p), &(pose * centre), &u, &v, r)
}

fn solve(
    object: &[Point2<f64>],
    views: &[Option<Vec<Point2<f64>>>],
    used: &[bool],
    (w, h): (u32, u32),
    circle_radius_m: Option<f64>,
    estimate_k3: bool,
) -> Result<IntrinsicsEstimate, IntrinsicsError> {
    let ni = if estimate_k3 { 9 } else { 8 };
    let ids: Vec<usize> = (0..views.len()).filter(|&i| used[i]).collect();
    let mut hs = Vec::new();
    let mut good = Vec::new();
    for &i in &ids {
        if let Some(hm) = homography(object, views[i].as_ref().expect("used views exist")) {
            hs.push(hm);
            good.push(i);
        }
    }
    if good.len() < 3 {
        return Err(IntrinsicsError::TooFewViews(good.len()));
    }
    let k = initial_camera_matrix(&hs, (w, h))?;
    let object3: Vec<Point3<f64>> = object.iter().map(|p| Point3::new(p.x, p.y, 0.0)).collect();
    let x0 = initial_params(&k, &hs, ni)?;
    let observed: Vec<Vec<Point2<f64>>> = good
        .iter()
        .map(|&i| views[i].clone().expect("used"))
        .collect();
    let mut problem = Problem {
        object: &object3,
        views: observed.clone(),
        ni,
    };
    let mut sol = levenberg_marquardt(&problem, DVector::from_vec(x0), 100);
    if let Some(r) = circle_radius_m {
        sol = refine_without_centroid_bias(&mut problem, &observed, sol, r);
    }
    let x = sol.x.as_slice();
    if !x[..4].iter().all(|v| v.is_finite() && *v > 0.0) {
        return Err(IntrinsicsError::Degenerate);
    }
    let intr = intrinsics_from(&x[..ni]);
    let n = object.len();
    let sig = sol.sigmas();
    let mut poses = vec![None; views.len()];
    let mut view_rms = vec![None; views.len()];
    let mut reprojected = vec![None; views.len()];
    let mut corrected = vec![None; views.len()];
    for (slot, &i) in good.iter().enumerate() {
        corrected[i] = Some(problem.views[slot].clone());
        let pose = pose_from_params(&x[ni + 6 * slot..ni + 6 + 6 * slot]);
        let r = &sol.residuals.as_slice()[slot * 2 * n..(slot + 1) * 2 * n];
        view_rms[i] = Some((r.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt());
        reprojected[i] = Some(
            object3
                .iter()
                .map(|o| project_or_far(&intr, &(pose * o)))
                .collect(),
        );
        poses[i] = Some(pose);
    }
    let points = n * good.len();
    let rms = (sol.cost() / points as f64).sqrt();
    let sigma = IntrinsicSigmas {
        fx: sig[0],
        fy: sig[1],
        cx: sig[2],
        cy: sig[3],
        dist: [
            sig[4],
            sig[5],
            sig[6],
            sig[7],
            if ni == 9 { sig[8] } else { 0.0 },
        ],
    };
    let warnings = determination_warnings(&sigma, x[0], rms);
    Ok(IntrinsicsEstimate {
        intrinsics: intr,
        poses,
        rms_px: rms,
        view_rms_px: view_rms,
        reprojected,
        corrected,
        sigma,
        points_used: points,
        warnings,
    })
}

/// A first camera matrix from the homographies: Zhang's closed form on
/// homographies conditioned by a guess (focal length the image's larger
/// side, centre the image's), or, where that is implausible, the focal
/// lengths with the centre known.
fn initial_camera_matrix(
    hs: &[Homography],
    (w, h): (u32, u32),
) -> Result<Matrix3<f64>, IntrinsicsError> {
    let f0 = w.max(h) as f64;
    let k0 = Matrix3::new(
        f0,
        0.0,
        w as f64 / 2.0,
        0.0,
        f0,
        h as f64 / 2.0,
        0.0,
        0.0,
        1.0,
    );
    let k0i = k0.try_inverse().expect("k0 invertible");
    let pre: Vec<Matrix3<f64>> = hs.iter().map(|h| k0i * h.matrix()).collect();
    let plausible = |k: &Matrix3<f64>| {
        let kk = k0 * k;
        kk[(0, 0)] > 0.05 * f0
            && kk[(0, 0)] < 50.0 * f0
            && (kk[(0, 0)] / kk[(1, 1)] - 1.0).abs() < 0.3
            && kk[(0, 2)] > 0.0
            && kk[(0, 2)] < w as f64
            && kk[(1, 2)] > 0.0
            && kk[(1, 2)] < h as f64
    };
    match closed_form(&pre).filter(plausible) {
        Some(k) => Ok(k0 * k),
        None => {
            let k = known_centre(&pre)
                .map(|k| k0 * k)
                .ok_or(IntrinsicsError::Degenerate)?;
            Ok(Matrix3::new(
                k[(0, 0)],
                0.0,
                w as f64 / 2.0,
                0.0,
                k[(1, 1)],
                h as f64 / 2.0,
                0.0,
                0.0,
                1.0,
            ))
        }
    }
}

/// The refinement's start: intrinsics (no distortion) and each view's
/// pose from its homography.
fn initial_params(
    k: &Matrix3<f64>,
    hs: &[Homography],
    ni: usize,
) -> Result<Vec<f64>, IntrinsicsError> {
    let mut x0 = vec![
        k[(0, 0)],
        k[(1, 1)],
        k[(0, 2)],
        k[(1, 2)],
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ];
    x0.truncate(ni);
    for hm in hs {
        let pose = pose_from_homography(k, hm).ok_or(IntrinsicsError::Degenerate)?;
        x0.extend(pose_params(&pose).iter());
    }
    Ok(x0)
}

/// Two more rounds with the detections moved by the perspective bias of a
/// circle's centroid (radius `r`) at the current estimate.
fn refine_without_centroid_bias(
    problem: &mut Problem,
    observed: &[Vec<Point2<f64>>],
    mut sol: Solution,
    r: f64,
) -> Solution {
    let ni = problem.ni;
    for _ in 0..2 {
        let x = sol.x.as_slice();
        let k = intrinsics_from(&x[..ni]);
        problem.views = observed
            .iter()
            .enumerate()
            .map(|(slot, obs)| {
                let pose = pose_from_params(&x[ni + 6 * slot..ni + 6 + 6 * slot]);
                obs.iter()
                    .zip(problem.object)
                    .map(|(m, o)| m - centroid_bias(&k, &pose, o, r))
                    .collect()
            })
            .collect();
        sol = levenberg_marquardt(&*problem, sol.x.clone(), 100);
    }
    sol
}

/// What the sigmas say a person should do about the views.
fn determination_warnings(sigma: &IntrinsicSigmas, fx: f64, rms: f64) -> Vec<String> {
    let mut warnings = Vec::new();
    let rel_f = sigma.fx.max(sigma.fy) / fx;
    // NaN (an unconstrained focal length) warns too.
    if rel_f.is_nan() || rel_f >= 0.01 {
        warnings.push(format!(
            "focal length poorly determined: sigma fx = {:.1} px ({:.1}%) although the RMS is {rms:.3} px; add views tilted 20-40 degrees in different directions",
            sigma.fx,
            100.0 * rel_f
        ));
    }
    if sigma.cx.is_nan() || sigma.cy.is_nan() || sigma.cx.max(sigma.cy) >= 10.0 {
        warnings.push(format!(
            "principal point poorly determined: sigma cx = {:.1} px, cy = {:.1} px; add views with the board near the image corners",
            sigma.cx, sigma.cy
        ));
    }
    warnings
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::board::BoardSpec;

    fn truth() -> Intrinsics {
        Intrinsics {
            k: Matrix3::new(1740.0, 0.0, 1031.0, 0.0, 1736.0, 760.0, 0.0, 0.0, 1.0),
            dist: Distortion::from_array([-0.12, 0.05, 0.0004, -0.0003, 0.01]),
        }
    }

    fn poses() -> Vec<Isometry3<f64>> {
        (0..8)
            .map(|i| {
                let a = i as f64;
                Isometry3::from_parts(
                    Translation3::new(-0.3 + 0.08 * a, 0.2 - 0.05 * a, 1.6 + 0.2 * a),
                    UnitQuaternion::from_euler_angles(
                        0.5 * (a * 1.3).sin(),
                        0.5 * (a * 0.7 + 1.0).cos(),
                        0.3 * (a * 2.1).sin(),
                    ),
                )
            })
            .collect()
    }

    /// The board's circles seen in every view of `poses()` through the true
    /// intrinsics, each coordinate plus `noise()` pixels.
    fn views_with(
        object: &[Point2<f64>],
        mut noise: impl FnMut() -> f64,
    ) -> Vec<Option<Vec<Point2<f64>>>> {
        let t = truth();
        poses()
            .iter()
            .map(|p| {
                Some(
                    object
                        .iter()
                        .map(|o| {
                            let q = t.project(&(p * Point3::new(o.x, o.y, 0.0))).unwrap();
                            Point2::new(q.x + noise(), q.y + noise())
                        })
                        .collect(),
                )
            })
            .collect()
    }

    #[test]
    fn closed_form_and_lm_recover_exact_intrinsics() {
        let board = BoardSpec::parse("circles:7x5:60").unwrap();
        let object = board.object_points();
        let t = truth();
        let views = views_with(&object, || 0.0);
        let est = calibrate_intrinsics(&object, &views, (2048, 1536), None, K3::Estimated).unwrap();
        let k = est.intrinsics.k;
        assert!(est.rms_px < 1e-6, "rms {}", est.rms_px);
        assert!(
            (k[(0, 0)] - 1740.0).abs() < 1e-3 && (k[(1, 1)] - 1736.0).abs() < 1e-3,
            "{k}"
        );
        assert!(
            (k[(0, 2)] - 1031.0).abs() < 1e-3 && (k[(1, 2)] - 760.0).abs() < 1e-3,
            "{k}"
        );
        let d = est.intrinsics.dist.to_array();
        assert!(
            (d[0] + 0.12).abs() < 1e-5 && (d[2] - 0.0004).abs() < 1e-7,
            "{d:?}"
        );
        // Without distortion the closed form alone is exact.
        let hs: Vec<Matrix3<f64>> = poses()
            .iter()
            .map(|p| {
                let pin = Intrinsics {
                    dist: Distortion::default(),
                    ..t
                };
                let img: Vec<Point2<f64>> = object
                    .iter()
                    .map(|o| pin.project(&(p * Point3::new(o.x, o.y, 0.0))).unwrap())
                    .collect();
                homography(&object, &img).unwrap().matrix()
            })
            .collect();
        let kc = closed_form(&hs).unwrap();
        assert!(
            (kc[(0, 0)] - 1740.0).abs() < 1e-4 && (kc[(1, 2)] - 760.0).abs() < 1e-4,
            "{kc}"
        );
    }

    #[test]
    fn noisy_views_give_honest_sigmas_and_a_wrong_view_is_dropped() {
        let board = BoardSpec::parse("acircles:4x11:40").unwrap();
        let object = board.object_points();
        let mut k = 0u64;
        let mut noise = || {
            // A fixed pseudo-random sequence, uniform with sigma 0.3 px.
            k = k
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((k >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.3 * 12f64.sqrt()
        };
        let mut views = views_with(&object, &mut noise);
        views.push(None);
        // One view with two circles swapped: a wrong detection.
        let mut bad = views[2].clone().unwrap();
        bad.swap(0, 5);
        views.push(Some(bad));
        let est = calibrate_intrinsics(&object, &views, (2048, 1536), None, K3::Estimated).unwrap();
        assert!(est.poses[8].is_none() && est.poses[9].is_none());
        assert!(
            est.warnings.iter().any(|w| w.contains("view 9 dropped")),
            "{:?}",
            est.warnings
        );
        // 0.3 px per coordinate is 0.42 px of distance per point.
        assert!(
            (est.rms_px - 0.3 * 2f64.sqrt()).abs() < 0.06,
            "rms {}",
            est.rms_px
        );
        let fx = est.intrinsics.k[(0, 0)];
        assert!(
            (fx - 1740.0).abs() < 4.0 * est.sigma.fx + 0.5,
            "fx {fx} sigma {}",
            est.sigma.fx
        );
        assert!(calibrate_intrinsics(&object, &views[..2], (2048, 1536), None, K3::Fixed).is_err());
    }

    /// The reported sigmas are the scatter the estimates really have: 40
    /// calibrations of the same 8 views, each with its own image noise
    /// (Gaussian, 0.3 px per coordinate), scatter in fx, fy, cx and cy as
    /// the mean reported sigma says, within 30% (the standard deviation of
    /// 40 samples is itself uncertain by about 11%).
    #[test]
    fn reported_sigmas_match_the_scatter_of_repeated_calibrations() {
        use rand::{Rng, SeedableRng};
        let board = BoardSpec::parse("acircles:4x11:40").unwrap();
        let object = board.object_points();
        // Box-Muller: one Gaussian sample of sigma 0.3 px.
        let gauss = |rng: &mut rand_chacha::ChaCha8Rng| {
            let (u, v): (f64, f64) = (rng.gen::<f64>().max(1e-300), rng.gen());
            0.3 * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        };
        let (mut est, mut sig) = (Vec::new(), Vec::new());
        for seed in 0..40 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let views = views_with(&object, || gauss(&mut rng));
            let e =
                calibrate_intrinsics(&object, &views, (2048, 1536), None, K3::Estimated).unwrap();
            let k = e.intrinsics.k;
            est.push([k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)]]);
            sig.push([e.sigma.fx, e.sigma.fy, e.sigma.cx, e.sigma.cy]);
        }
        let n = est.len() as f64;
        for (c, name) in ["fx", "fy", "cx", "cy"].iter().enumerate() {
            let mean = est.iter().map(|e| e[c]).sum::<f64>() / n;
            let scatter =
                (est.iter().map(|e| (e[c] - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            let reported = sig.iter().map(|s| s[c]).sum::<f64>() / n;
            let ratio = reported / scatter;
            eprintln!("{name}: reported {reported:.3} px, scatter {scatter:.3} px");
            assert!(
                (0.7..1.3).contains(&ratio),
                "{name}: reported sigma {reported:.3} px, scatter {scatter:.3} px"
            );
        }
    }

    /// Auto keeps k3 where the views pin it down and fixes it at 0, saying
    /// so, where they leave the corners empty: the same nine views, once
    /// reaching the corners, once three times as far (the middle third of the image).
    #[test]
    fn auto_fixes_k3_only_when_the_views_leave_it_looser_than_lenses_differ() {
        use rand::{Rng, SeedableRng};
        let board = BoardSpec::parse("circles:7x5:60").unwrap();
        let object = board.object_points();
        let t = truth();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        // Nine boards 1.2 m away reaching into every corner and edge, each
        // tilted its own way.
        let spread: Vec<Isometry3<f64>> = (0..9)
            .map(|i| {
                let (c, r) = ((i % 3) as f64 - 1.0, (i / 3) as f64 - 1.0);
                Isometry3::from_parts(
                    Translation3::new(0.52 * c - 0.18, 0.38 * r - 0.12, 1.2),
                    UnitQuaternion::from_euler_angles(0.3 * r + 0.1, -0.3 * c + 0.1, 0.1 * c),
                )
            })
            .collect();
        let mut views = |scale: f64| -> Vec<Option<Vec<Point2<f64>>>> {
            spread
                .iter()
                .map(|p| {
                    let far = Isometry3::from_parts(
                        Translation3::from(p.translation.vector * scale),
                        p.rotation,
                    );
                    let pts = object.iter().map(|o| {
                        let q = t.project(&(far * Point3::new(o.x, o.y, 0.0))).unwrap();
                        Point2::new(
                            q.x + rng.gen_range(-0.05..0.05),
                            q.y + rng.gen_range(-0.05..0.05),
                        )
                    });
                    Some(pts.collect())
                })
                .collect()
        };
        let calibrate = |v: &[Option<Vec<Point2<f64>>>], k3| {
            calibrate_intrinsics(&object, v, (2048, 1536), None, k3).unwrap()
        };
        let near = views(1.0);
        let (auto, est) = (calibrate(&near, K3::Auto), calibrate(&near, K3::Estimated));
        assert!(
            est.sigma.dist[4] < K3_SPREAD,
            "sigma k3 {}",
            est.sigma.dist[4]
        );
        assert_eq!(auto.intrinsics, est.intrinsics);
        assert!(!auto.warnings.iter().any(|w| w.contains("k3 fixed")));
        let far = views(3.0);
        let (auto, est) = (calibrate(&far, K3::Auto), calibrate(&far, K3::Estimated));
        assert!(
            est.sigma.dist[4] > K3_SPREAD,
            "sigma k3 {}",
            est.sigma.dist[4]
        );
        assert_eq!(auto.intrinsics.dist.k3, 0.0);
        assert_eq!(auto.sigma.dist[4], 0.0);
        assert!(
            auto.warnings.iter().any(|w| w.contains("k3 fixed at 0")),
            "{:?}",
            auto.warnings
        );
    }
}
