//! The whole cross-calibration from views already in memory: detect the
//! board in each RGB and ToF image, calibrate the RGB intrinsics from the
//! RGB detections, lift the ToF detections to 3D, and solve one PnP over
//! the correspondences of every view for the ToF-to-RGB transform.
//!
//! A view whose board is not found in one camera is kept for what the other
//! camera gives (an RGB-only view still helps the intrinsics) and named in
//! the outcome; too few usable views is an error that says how many.

use super::blobs::{detect_blobs, detect_blobs_coarse, refine_centre, window_clipped, BlobParams};
use super::board::BoardSpec;
use super::bundle::{refine, Bundle, BundleView};
use super::grid::{find_grid, find_grid_completing, symmetries, GridDetection, GridError};
use super::model::{Calibration, Intrinsics};
use super::pnp::{solve_pnp, PnpError, PnpParams, PnpSolution};
use super::rays::{fit_rays, TofRays};
use super::tof::{board_points, intensity_image, BoardPoints};
use super::zhang::{calibrate_intrinsics, IntrinsicsError, IntrinsicsEstimate, K3};
use crate::frame::TofCloud;
use image::GrayImage;
use nalgebra::{Point2, Point3};

/// Finds the board in an 8-bit image. When nothing is found and most blobs
/// are tiny, the error says the board is too small or too far.
///
/// Images over 1.5 megapixels are searched at half size first (a quarter
/// of the work: 2048x1536 in about 50 ms), with the centres refined at full
/// size; if the board is not found there, the full-size search decides.
pub fn detect_board(img: &GrayImage, board: &BoardSpec) -> Result<GridDetection, GridError> {
    let params = BlobParams {
        dark: board.dark_on_light,
        ..BlobParams::default()
    };
    if img.width() as u64 * img.height() as u64 > 1_500_000 {
        if let Ok(d) = find_grid(&detect_blobs_coarse(img, &params), board) {
            return Ok(d);
        }
    }
    let blobs = detect_blobs(img, &params);
    let found = find_grid(&blobs, board);
    if found.is_ok() {
        return found;
    }
    // A small image (the ToF's 640x480) of a far board has circles two or
    // three pixels across, too coarse for the shape filters; at twice the
    // size (bilinear) they are ellipses again.
    let small = (img.width() as u64 * img.height() as u64) < 500_000;
    let big_blobs = small.then(|| {
        let big = image::imageops::resize(
            img,
            img.width() * 2,
            img.height() * 2,
            image::imageops::FilterType::Triangle,
        );
        detect_blobs(&big, &params)
    });
    if let Some(big_blobs) = &big_blobs {
        if let Ok(d) = find_grid(big_blobs, board) {
            return Ok(measured_natively(img, half_scale(d), &params));
        }
    }
    // Only then a board with a few inner circles too faint to be blobs,
    // completed where the others put them.
    if let Ok(d) = find_grid_completing(&blobs, board) {
        return Ok(refine_completed(img, d, &params));
    }
    if let Some(big_blobs) = &big_blobs {
        if let Ok(d) = find_grid_completing(big_blobs, board) {
            return Ok(measured_natively(img, half_scale(d), &params));
        }
    }
    found.map_err(|e| match e {
        GridError::NotFound(msg) => {
            let tiny = blobs.iter().filter(|b| b.radius < 1.6).count();
            if tiny * 2 >= board.len() {
                GridError::NotFound(format!(
                    "{msg}; {tiny} of the blobs are under 3 px across: the board is too small or too far in this {}x{} image, bring it closer or use a board with larger circles",
                    img.width(),
                    img.height()
                ))
            } else {
                GridError::NotFound(msg)
            }
        }
        other => other,
    })
}

/// The circles the grid search completed from its homography, refined to
/// their grey-weighted centroids in the image the blobs came from: a faint
/// circle is still darker than the board around it.
fn refine_completed(img: &GrayImage, d: GridDetection, params: &BlobParams) -> GridDetection {
    let which = d.completed.clone();
    remeasured(img, d, params, &which)
}

/// Every centre of a board found in the doubled image, measured again on
/// the camera's own pixels: the doubling only makes a far board's circles
/// findable, and its interpolated grey moved their centroids (V1: the
/// principal point 1.02 -> 0.69 px, rotation 0.034 -> 0.024 deg).
fn measured_natively(img: &GrayImage, d: GridDetection, params: &BlobParams) -> GridDetection {
    let all: Vec<usize> = (0..d.centres.len()).collect();
    remeasured(img, d, params, &all)
}

/// Centres `which` of `d` replaced by their grey-weighted centroids in `img`.
fn remeasured(
    img: &GrayImage,
    mut d: GridDetection,
    params: &BlobParams,
    which: &[usize],
) -> GridDetection {
    if !which.is_empty() {
        let dark = super::blobs::dark_blobs(img, params.dark);
        for &k in which {
            d.centres[k] = refine_centre(&dark, d.centres[k], d.radius_px);
        }
    }
    d
}

/// A detection in an image of twice the size, in the original's pixels
/// (pixel centres at integer coordinates in both: x = (X - 0.5) / 2).
fn half_scale(d: GridDetection) -> GridDetection {
    let to_half = nalgebra::Matrix3::new(0.5, 0.0, -0.25, 0.0, 0.5, -0.25, 0.0, 0.0, 1.0);
    GridDetection {
        centres: d
            .centres
            .iter()
            .map(|c| Point2::new((c.x - 0.5) / 2.0, (c.y - 0.5) / 2.0))
            .collect(),
        radius_px: d.radius_px / 2.0,
        step_px: d.step_px / 2.0,
        homography: super::homography::Homography::from_matrix(to_half * d.homography.matrix()),
        completed: d.completed,
    }
}

/// What one view gave.
#[derive(Clone, Debug)]
pub struct ViewDetection {
    pub rgb: Result<GridDetection, ViewError>,
    pub tof: Result<BoardPoints, ViewError>,
    /// The ToF detection in the intensity image, for the report.
    pub tof_grid: Option<GridDetection>,
    /// The ToF rays this view's cloud gave.
    pub rays: Option<TofRays>,
    /// RGB circles whose surroundings reach full scale (`window_clipped`).
    pub rgb_clipped: usize,
}

/// Why one camera of a view gave no board, with the cause kept.
#[derive(Clone, Debug, thiserror::Error, PartialEq)]
pub enum ViewError {
    #[error("RGB")]
    Rgb(#[source] GridError),
    #[error("ToF")]
    TofGrid(#[source] GridError),
    #[error("ToF")]
    TofRays(#[source] super::rays::RaysError),
    #[error("ToF")]
    TofPoints(#[source] super::tof::TofError),
}

/// Detects the board in one view (RGB as grey, ToF cloud). The ToF rays
/// always come from the cloud; a camera's factory lens is only compared
/// with them (`TofLens`), since the cloud is what the points were made with.
pub fn detect_view(
    rgb: &GrayImage,
    tof: &TofCloud,
    board: &BoardSpec,
    circle_radius_m: f64,
) -> ViewDetection {
    let rgb_det = detect_board(rgb, board).map_err(ViewError::Rgb);
    let rays = fit_rays(tof).map_err(ViewError::TofRays);
    let grid = detect_board(&intensity_image(tof), board).map_err(ViewError::TofGrid);
    let tof_pts = match (&rays, &grid) {
        (Ok(r), Ok(g)) => {
            board_points(tof, r, g, board, circle_radius_m).map_err(ViewError::TofPoints)
        }
        (Err(e), _) | (_, Err(e)) => Err(e.clone()),
    };
    let rgb_clipped = rgb_det.as_ref().map_or(0, |d| {
        d.centres
            .iter()
            .filter(|&&c| window_clipped(rgb, c, d.radius_px))
            .count()
    });
    ViewDetection {
        rgb_clipped,
        rgb: rgb_det,
        tof: tof_pts,
        tof_grid: grid.ok(),
        rays: rays.ok(),
    }
}

/// A k3 more uncertain than this moves the image corners by tenths of a
/// pixel (r^6 is about 0.15 there for the Triton's lens).
pub const K3_LOOSE: f64 = 0.004;

/// A principal point more uncertain than this (one sigma, either axis)
/// cannot be trusted to the 0.3 px asked of it (issue 28): with the sigmas
/// counting each ToF board as what it carries, the views alone say so (on
/// the simulated site-quality rigs, 0.32-0.71 px).
pub const CENTRE_LOOSE_PX: f64 = 0.3;

/// Above this RMS the cloud does not follow a lens model: it has been
/// resampled or filtered, and its rays rest on the correction grid alone.
pub const RAYS_WARN_PX: f64 = 0.1;
/// A factory lens further than this from the cloud's rays is not the lens
/// the points were made with.
pub const FACTORY_WARN_PX: f64 = 0.5;

/// What the ToF lens fit found over the views, for the report.
#[derive(Clone, Debug)]
pub struct TofLens {
    /// The rays of the view whose fit used the most pixels.
    pub rays: TofRays,
    /// The worst view's fit residual, pixels RMS.
    pub worst_rms_px: f64,
    /// The camera's factory lens against the fitted rays: (RMS, largest)
    /// pixel difference over the frame, when the recording has one.
    pub factory_px: Option<(f64, f64)>,
}

/// Sums up the views' ray fits, and compares a factory lens with them.
fn tof_lens(views: &[ViewDetection], factory: Option<Intrinsics>) -> Option<TofLens> {
    let fits: Vec<&TofRays> = views.iter().filter_map(|v| v.rays.as_ref()).collect();
    let best = fits.iter().max_by_key(|r| r.samples)?;
    let factory_px = factory.map(|f| best.disagreement_px(&TofRays::from_lens(f, best.size)));
    Some(TofLens {
        rays: (*best).clone(),
        worst_rms_px: fits.iter().map(|r| r.rms_px).fold(0.0, f64::max),
        factory_px,
    })
}

#[derive(Debug, thiserror::Error)]
pub enum RigError {
    #[error("RGB intrinsics")]
    Intrinsics(#[from] IntrinsicsError),
    #[error("ToF-to-RGB pose: {views} views have the board in both cameras, at least {needed} are needed")]
    TooFewPairs { views: usize, needed: usize },
    #[error("ToF-to-RGB pose")]
    Pnp(#[from] PnpError),
}

/// The outcome of a calibration, with everything the report shows.
#[derive(Clone, Debug)]
pub struct RigCalibration {
    pub calibration: Calibration,
    /// The RGB-only estimate (Zhang), which the joint refinement starts from.
    pub intrinsics: IntrinsicsEstimate,
    /// Both cameras refined together: the calibration's intrinsics and pose.
    pub bundle: Bundle,
    pub pnp: PnpSolution,
    /// Per view: the ToF centres' reprojection error in the RGB image
    /// (pixels, RMS), where the view took part in the pose.
    pub view_pose_rms_px: Vec<Option<f64>>,
    /// Per view: the ToF centres projected into the RGB image by the result.
    pub tof_reprojected: Vec<Option<Vec<Point2<f64>>>>,
    pub pairs_used: usize,
    /// The ToF lens, when any view's cloud gave its rays.
    pub tof_lens: Option<TofLens>,
    pub warnings: Vec<String>,
}

impl RigCalibration {
    /// Where view `k`'s circles lie in the ToF image by this calibration
    /// (the board's pose in the joint fit, which the RGB view alone fixes
    /// when the ToF camera missed it; the ToF rays): for a view whose ToF
    /// board was missed, where to look.
    pub fn tof_centres_expected(&self, board: &BoardSpec, k: usize) -> Option<Vec<Point2<f64>>> {
        // The joint fit holds the views the intrinsics used, in order.
        let poses = &self.intrinsics.poses;
        poses.get(k)?.as_ref()?;
        let slot = poses[..k].iter().filter(|p| p.is_some()).count();
        let board_to_tof = *self.bundle.boards_to_tof.get(slot)?;
        let rays = &self.tof_lens.as_ref()?.rays;
        board
            .object_points()
            .iter()
            .map(|p| rays.pixel(&(board_to_tof * Point3::new(p.x, p.y, 0.0))))
            .collect()
    }
}

/// Calibrates intrinsics and the rig from detected views.
pub fn solve_rig(
    board: &BoardSpec,
    views: &[ViewDetection],
    image_size: (u32, u32),
    circle_radius_m: f64,
    k3: K3,
    tof_factory: Option<Intrinsics>,
) -> Result<RigCalibration, RigError> {
    let solve = |estimate_k3| {
        solve_rig_once(
            board,
            views,
            image_size,
            circle_radius_m,
            estimate_k3,
            tof_factory,
        )
    };
    let first = solve(k3.estimated_first())?;
    // Both cameras' fit decides, not the RGB intrinsics': the ToF boards
    // tighten k3 as they tighten the principal point.
    match k3.fallback(first.bundle.sigma_k3_white) {
        Some(why) => {
            let mut rig = solve(false)?;
            rig.warnings.push(why);
            Ok(rig)
        }
        None => Ok(first),
    }
}

/// `solve_rig` with k3 either estimated or fixed at 0.
fn solve_rig_once(
    board: &BoardSpec,
    views: &[ViewDetection],
    image_size: (u32, u32),
    circle_radius_m: f64,
    estimate_k3: bool,
    tof_factory: Option<Intrinsics>,
) -> Result<RigCalibration, RigError> {
    let k3 = if estimate_k3 {
        K3::Estimated
    } else {
        K3::Fixed
    };
    let tof_lens = tof_lens(views, tof_factory);
    let object = board.object_points();
    let detected: Vec<Option<Vec<Point2<f64>>>> = views
        .iter()
        .map(|v| v.rgb.as_ref().ok().map(|d| d.centres.clone()))
        .collect();
    let intr = calibrate_intrinsics(&object, &detected, image_size, Some(circle_radius_m), k3)?;
    // The circle centres as the RGB camera sees them, centroid bias removed.
    let rgb_views = intr.corrected.clone();
    let k = intr.intrinsics;
    let pairs: Vec<usize> = (0..views.len())
        .filter(|&i| intr.poses[i].is_some() && views[i].tof.is_ok())
        .collect();
    if pairs.len() < 2 {
        return Err(RigError::TooFewPairs {
            views: pairs.len(),
            needed: 2,
        });
    }
    let syms = symmetries(board);
    let mut perm: Vec<usize> = vec![0; views.len()];
    let paired = Paired {
        views,
        rgb: &rgb_views,
        pairs: &pairs,
        syms: &syms,
    };
    let params = PnpParams::default();
    let (w, m) = paired.stack(&perm);
    let mut sol = solve_pnp(&k, &w, &m, &params)?;
    let mut warnings = intr.warnings.clone();
    // A symmetric board may have been ordered one way in the RGB image and
    // the other in the ToF image; the first pose tells which.
    if paired.reorder(&k, &sol, &mut perm, &mut warnings) {
        let (w, m) = paired.stack(&perm);
        sol = solve_pnp(&k, &w, &m, &params)?;
    }
    // Both cameras at once (see `bundle`): the ToF boards pin the RGB
    // principal point that Zhang's planes leave loose.
    let bundle = joint_refinement(
        board,
        views,
        &intr,
        &rgb_views,
        &pairs,
        &syms,
        &perm,
        &sol,
        estimate_k3,
    );
    let k = bundle.intrinsics;
    sol.pose = bundle.tof_to_rgb;
    sol.sigma_rotation_deg = bundle.sigma_rotation_deg;
    sol.sigma_translation_mm = bundle.sigma_translation_mm;
    let (w, m) = paired.stack(&perm);
    let kept: Vec<f64> = w
        .iter()
        .zip(&m)
        .zip(&sol.inliers)
        .filter(|(_, &inlier)| inlier)
        .filter_map(|((p, obs), _)| k.project(&(sol.pose * p)).map(|q| (q - obs).norm_squared()))
        .collect();
    sol.rms_px = (kept.iter().sum::<f64>() / kept.len().max(1) as f64).sqrt();
    let (view_pose_rms, tof_reprojected) = paired.per_view(&k, &sol, &perm);
    warnings.extend(rig_warnings(&sol, &params, &bundle, tof_lens.as_ref()));
    warnings.extend(clipping_warning(views, board.len()));
    let rot = sol.pose.rotation.to_rotation_matrix();
    let mut calibration =
        Calibration::new(k.k, k.dist.to_array(), rot, sol.pose.translation.vector);
    calibration.image_size = Some(image_size);
    Ok(RigCalibration {
        calibration,
        pairs_used: pairs.len(),
        intrinsics: intr,
        pnp: sol,
        view_pose_rms_px: view_pose_rms,
        tof_reprojected,
        tof_lens,
        bundle,
        warnings,
    })
}

/// What the fit says a person should check or do.
fn rig_warnings(
    sol: &PnpSolution,
    params: &PnpParams,
    bundle: &Bundle,
    tof_lens: Option<&TofLens>,
) -> Vec<String> {
    let mut warnings = Vec::new();
    let outliers = sol.inliers.iter().filter(|i| !**i).count();
    if outliers > 0 {
        warnings.push(format!(
            "{outliers} of {} ToF-RGB correspondences were outliers (over {} px) and left out of the pose",
            sol.inliers.len(),
            params.threshold_px
        ));
    }
    if sol.sigma_rotation_deg > 0.05 || sol.sigma_translation_mm > 2.0 {
        warnings.push(format!(
            "the rig pose is poorly determined (sigma {:.3} deg, {:.1} mm): add views nearer the cameras and at different depths",
            sol.sigma_rotation_deg, sol.sigma_translation_mm
        ));
    }
    let [_, _, scx, scy] = bundle.sigma_k;
    if scx.max(scy) > CENTRE_LOOSE_PX {
        warnings.push(format!(
            "the RGB principal point is poorly determined (+- {scx:.2}, {scy:.2} px): add views with the board nearer the cameras, at several depths, across the whole image"
        ));
    }
    if bundle.sigma_dist[4] > K3_LOOSE {
        warnings.push(format!(
            "k3 is poorly determined (+- {:.4}): the boards left the image corners empty; record views with the board in every corner",
            bundle.sigma_dist[4]
        ));
    }
    if let Some(l) = tof_lens {
        if l.worst_rms_px > RAYS_WARN_PX {
            warnings.push(format!(
                "the ToF cloud does not follow a lens model (fit residual up to {:.2} px RMS): its rays come from the correction grid; check that the camera's point filters and resampling are off",
                l.worst_rms_px
            ));
        }
        if let Some((rms, worst)) = l.factory_px.filter(|f| f.1 > FACTORY_WARN_PX) {
            warnings.push(format!(
                "the ToF camera's factory lens differs from the rays its cloud was made with by {rms:.2} px RMS, {worst:.2} px at worst: the fitted rays were used"
            ));
        }
    }
    warnings
}

/// Names the views whose RGB board is overexposed: on a tenth of the
/// circles or more, the white around them reaches full scale.
fn clipping_warning(views: &[ViewDetection], circles: usize) -> Option<String> {
    let clipped: Vec<String> = views
        .iter()
        .enumerate()
        .filter(|(_, v)| v.rgb_clipped * 10 >= circles && v.rgb_clipped > 0)
        .map(|(i, v)| format!("{i} ({} of {circles} circles)", v.rgb_clipped))
        .collect();
    (!clipped.is_empty()).then(|| {
        format!(
            "the RGB board's white reaches full scale around the circles of view{} {}: a clipped rim moves a circle's centre by up to 0.07 px (0.02 px on a view's mean); lower the RGB exposure or gain while calibrating",
            if clipped.len() > 1 { "s" } else { "" },
            clipped.join(", ")
        )
    })
}

/// One view's circle centres in an image.
type Centres = Vec<Point2<f64>>;

/// The views with the board in both cameras, and how their ToF centres
/// are put in the RGB detection's order.
struct Paired<'a> {
    views: &'a [ViewDetection],
    /// The RGB centres with their centroid bias removed, per view.
    rgb: &'a [Option<Vec<Point2<f64>>>],
    pairs: &'a [usize],
    /// The board's symmetries: orderings of its circles.
    syms: &'a [Vec<usize>],
}

impl Paired<'_> {
    /// Every pair's ToF centres and RGB circles, stacked, view `i`'s ToF
    /// centres in the ordering `perm[i]`.
    fn stack(&self, perm: &[usize]) -> (Vec<Point3<f64>>, Vec<Point2<f64>>) {
        let (mut w, mut m) = (Vec::new(), Vec::new());
        for &i in self.pairs {
            let tof = &self.views[i].tof.as_ref().expect("paired").centres;
            let rgb = self.rgb[i].as_ref().expect("paired");
            let p = &self.syms[perm[i]];
            for (c, obs) in rgb.iter().enumerate() {
                w.push(tof[p[c]]);
                m.push(*obs);
            }
        }
        (w, m)
    }

    /// Gives each view the ordering its pose fits best; whether any changed.
    fn reorder(
        &self,
        k: &Intrinsics,
        sol: &PnpSolution,
        perm: &mut [usize],
        warnings: &mut Vec<String>,
    ) -> bool {
        if self.syms.len() < 2 {
            return false;
        }
        let mut changed = false;
        for &i in self.pairs {
            let error = |a: usize| view_error(k, sol, self.views, self.rgb, i, &self.syms[a]);
            let best = (0..self.syms.len())
                .min_by(|&a, &b| error(a).total_cmp(&error(b)))
                .expect("identity");
            if best != perm[i] {
                perm[i] = best;
                changed = true;
                warnings.push(format!(
                    "view {i}: the symmetric board was ordered differently in the two cameras; reordered"
                ));
            }
        }
        changed
    }

    /// Per view: the ToF centres' RMS error in the RGB image, and the ToF
    /// centres projected there.
    fn per_view(
        &self,
        k: &Intrinsics,
        sol: &PnpSolution,
        perm: &[usize],
    ) -> (Vec<Option<f64>>, Vec<Option<Centres>>) {
        let n = self.views.len();
        let (mut rms, mut projected) = (vec![None; n], vec![None; n]);
        for &i in self.pairs {
            let order = &self.syms[perm[i]];
            rms[i] = Some(view_error(k, sol, self.views, self.rgb, i, order));
            let tof = &self.views[i].tof.as_ref().expect("paired").centres;
            projected[i] = Some(
                order
                    .iter()
                    .map(|&j| {
                        k.project(&(sol.pose * tof[j]))
                            .unwrap_or(Point2::new(f64::NAN, f64::NAN))
                    })
                    .collect(),
            );
        }
        (rms, projected)
    }
}

/// The views as `bundle` takes them: every view the intrinsics used, with
/// its ToF centres (in RGB board order, the pose's outliers left out)
/// where the view has them.
#[allow(clippy::too_many_arguments)]
fn joint_refinement(
    board: &BoardSpec,
    views: &[ViewDetection],
    intr: &IntrinsicsEstimate,
    rgb_views: &[Option<Vec<Point2<f64>>>],
    pairs: &[usize],
    syms: &[Vec<usize>],
    perm: &[usize],
    sol: &PnpSolution,
    estimate_k3: bool,
) -> Bundle {
    let object: Vec<Point3<f64>> = board
        .object_points()
        .iter()
        .map(|p| Point3::new(p.x, p.y, 0.0))
        .collect();
    let mut stacked = 0usize;
    let bviews: Vec<BundleView> = (0..views.len())
        .filter_map(|i| {
            let board_to_rgb = intr.poses[i]?;
            let rgb = rgb_views[i].clone()?;
            let mut tof_normal = nalgebra::Vector3::z();
            let mut tof_plane_sigma_m = 1.0;
            let tof = if pairs.contains(&i) {
                let b = views[i].tof.as_ref().expect("paired");
                tof_normal = b.plane.normal;
                tof_plane_sigma_m = b.plane_rms_m / (b.plane_points.max(1) as f64).sqrt();
                let t = &b.centres;
                let p = &syms[perm[i]];
                let tof = (0..rgb.len())
                    .map(|c| sol.inliers[stacked + c].then_some(t[p[c]]))
                    .collect();
                stacked += rgb.len();
                tof
            } else {
                vec![None; rgb.len()]
            };
            Some(BundleView {
                rgb,
                tof,
                tof_normal,
                tof_plane_sigma_m,
                board_to_rgb,
            })
        })
        .collect();
    refine(&object, &bviews, &intr.intrinsics, &sol.pose, estimate_k3)
}

fn view_error(
    k: &Intrinsics,
    sol: &PnpSolution,
    views: &[ViewDetection],
    rgb_views: &[Option<Vec<Point2<f64>>>],
    i: usize,
    perm: &[usize],
) -> f64 {
    let tof: &[Point3<f64>] = &views[i].tof.as_ref().expect("paired").centres;
    let rgb = rgb_views[i].as_ref().expect("paired");
    let sum: f64 = rgb
        .iter()
        .enumerate()
        .map(|(c, obs)| {
            k.project(&(sol.pose * tof[perm[c]]))
                .map_or(1e6, |p| (p - obs).norm_squared())
        })
        .sum();
    (sum / rgb.len() as f64).sqrt()
}
