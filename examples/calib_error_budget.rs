//! Where a simulated cross-calibration's error comes from: calibrates one
//! `simulate calibration` recording as `calibrate` does, then again with
//! the simulator's truth put in place of each camera's detections in turn
//! (the RGB circle centres; the ToF circle centres), and prints each
//! solve's principal-point, focal, rotation and translation error beside
//! the sigma it reports, and every view's detection error against the
//! truth. An error that vanishes when one input is true lies in that
//! input's detection. The ToF centres' error is then split in two: the
//! board plane fitted to the cloud, and the rays through the circles.
//!
//!     cargo run --release --example calib_error_budget -- REC

use nalgebra::{Isometry3, Matrix3, Point2, Point3, Rotation3, Translation3, UnitQuaternion};
use oresight::calib::board::BoardSpec;
use oresight::calib::model::circle_centroid_bias;
use oresight::calib::rig::{detect_view, solve_rig, ViewDetection};
use oresight::calib::tof::on_plane;
use oresight::calib::zhang::K3;
use oresight::calib::Calibration;
use oresight::plane::Plane;
use oresight::recording::read_truth;
use oresight::source::replay::ReplaySource;
use rayon::prelude::*;
use std::path::Path;

/// What the truth says each camera should have detected in one view.
struct TrueView {
    /// Where each circle's centroid lands in the RGB image.
    rgb: Vec<Point2<f64>>,
    /// Each circle centre in the ToF frame.
    tof: Vec<Point3<f64>>,
}

fn main() -> anyhow::Result<()> {
    let rec = std::env::args()
        .nth(1)
        .ok_or_else(|| anyhow::anyhow!("usage: calib_error_budget REC"))?;
    let src = ReplaySource::open(Path::new(&rec), false, false)?;
    let meta = src.meta().clone();
    let m = meta
        .board
        .clone()
        .ok_or_else(|| anyhow::anyhow!("{rec}: not a calibration recording"))?;
    let board = BoardSpec::from_meta(&m.kind, m.cols, m.rows, m.spacing_mm, m.dark_on_light)
        .map_err(|e| anyhow::anyhow!("{rec}: [board]: {e}"))?;
    let radius_m = m.diameter_mm / 2000.0;
    let truth = oresight::calib::load_calibration(&src.layout().truth_calibration())?;
    let entries = src.entries().to_vec();
    let views: Vec<ViewDetection> = entries
        .par_iter()
        .map(|e| {
            let pair = src.read(e).expect("a readable view");
            let grey = image::DynamicImage::ImageRgb8(pair.rgb.image).to_luma8();
            detect_view(&grey, &pair.tof.decode(), &board, radius_m)
        })
        .collect();
    let mut true_views = Vec::new();
    for e in &entries {
        let pose = read_truth(src.layout(), e.index)?
            .board_pose
            .ok_or_else(|| anyhow::anyhow!("view {}: no board pose in its truth", e.index))?;
        let pose = Isometry3::from_parts(
            Translation3::from(nalgebra::Vector3::from(pose.t_mm) / 1000.0),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                Matrix3::from_fn(|i, j| pose.r[i][j]),
            )),
        );
        true_views.push(true_view(&truth, &board, &pose, radius_m));
    }
    for (i, (v, t)) in views.iter().zip(&true_views).enumerate() {
        println!("view {i:2}: {}", detection_error(v, t));
    }
    let size = (meta.rgb.camera.width, meta.rgb.camera.height);
    let solve = |name: &str, views: &[ViewDetection]| match solve_rig(
        &board,
        views,
        size,
        radius_m,
        K3::Auto,
        None,
    ) {
        Ok(rig) => println!("{name:<22} {}", solution_error(&rig, &truth)),
        Err(e) => println!("{name:<22} no solution: {e}"),
    };
    solve("detected", &views);
    let with = |rgb: bool, tof: bool| -> Vec<ViewDetection> {
        let mut out = views.clone();
        for (v, t) in out.iter_mut().zip(&true_views) {
            if let (true, Ok(d)) = (rgb, &mut v.rgb) {
                d.centres = t.rgb.clone();
            }
            if let (true, Ok(b)) = (tof, &mut v.tof) {
                b.centres = t.tof.clone();
            }
        }
        out
    };
    solve("true RGB centres", &with(true, false));
    solve("true ToF centres", &with(false, true));
    solve("both true", &with(true, true));
    // The ToF centres' error in its two parts, each alone beside true RGB
    // centres: the board plane (true rays met by the detected plane), and
    // the rays (detected rays met by the true plane).
    let split = |true_rays: bool| -> anyhow::Result<Vec<ViewDetection>> {
        let mut out = with(true, false);
        for (v, t) in out.iter_mut().zip(&true_views) {
            if let Ok(b) = &mut v.tof {
                let (points, plane) = if true_rays {
                    (&t.tof, b.plane)
                } else {
                    let last = t.tof.len() - 1;
                    let plane = Plane::through(&t.tof[0], &t.tof[1], &t.tof[last])
                        .ok_or_else(|| anyhow::anyhow!("a true board without a plane"))?;
                    (&b.centres, plane)
                };
                let rays: Vec<Point2<f64>> = points
                    .iter()
                    .map(|p| Point2::new(p.x / p.z, p.y / p.z))
                    .collect();
                b.centres = on_plane(&plane, &rays)?;
            }
        }
        Ok(out)
    };
    solve("true RGB, ToF plane", &split(true)?);
    solve("true RGB, ToF rays", &split(false)?);
    Ok(())
}

fn true_view(truth: &Calibration, board: &BoardSpec, pose: &Isometry3<f64>, r: f64) -> TrueView {
    let k = truth.rgb;
    let (u, v) = (
        pose.rotation * nalgebra::Vector3::x(),
        pose.rotation * nalgebra::Vector3::y(),
    );
    let far = |q: &Point3<f64>| k.project(q).unwrap_or(Point2::new(1e6, 1e6));
    let in_rgb: Vec<Point3<f64>> = board
        .object_points()
        .iter()
        .map(|o| pose * Point3::new(o.x, o.y, 0.0))
        .collect();
    let to_tof = truth.tof_to_rgb.inverse();
    TrueView {
        rgb: in_rgb
            .iter()
            .map(|c| far(c) + circle_centroid_bias(&far, c, &u, &v, r))
            .collect(),
        tof: in_rgb.iter().map(|c| to_tof * c).collect(),
    }
}

/// One view's detection errors: RGB pixels (mean and RMS), ToF centres
/// (mean along the ray and RMS across it, mm).
fn detection_error(v: &ViewDetection, t: &TrueView) -> String {
    let mut s = String::new();
    if let Ok(d) = &v.rgb {
        let e: Vec<nalgebra::Vector2<f64>> =
            d.centres.iter().zip(&t.rgb).map(|(a, b)| a - b).collect();
        let mean = e.iter().sum::<nalgebra::Vector2<f64>>() / e.len() as f64;
        let rms = (e.iter().map(|e| e.norm_squared()).sum::<f64>() / e.len() as f64).sqrt();
        s += &format!(
            "RGB mean ({:+.3}, {:+.3}) px, RMS {rms:.3} px",
            mean.x, mean.y
        );
    } else {
        s += "RGB not found";
    }
    if let Ok(b) = &v.tof {
        let (mut along, mut across, n) = (0.0, 0.0, b.centres.len() as f64);
        for (a, c) in b.centres.iter().zip(&t.tof) {
            let ray = c.coords.normalize();
            let e = a - c;
            along += ray.dot(&e);
            across += (e - ray * ray.dot(&e)).norm_squared();
        }
        s += &format!(
            " | ToF mean along the ray {:+.2} mm, RMS across {:.2} mm",
            along / n * 1e3,
            (across / n).sqrt() * 1e3
        );
    } else {
        s += " | ToF not found";
    }
    s
}

fn solution_error(rig: &oresight::calib::rig::RigCalibration, truth: &Calibration) -> String {
    let (k, kt) = (rig.calibration.rgb.k, truth.rgb.k);
    let b = &rig.bundle;
    let dt = (rig.calibration.tof_to_rgb.translation.vector - truth.tof_to_rgb.translation.vector)
        * 1000.0;
    let dr = (rig.calibration.tof_to_rgb.rotation.inverse() * truth.tof_to_rgb.rotation).angle();
    format!(
        "principal point ({:+.3}, {:+.3}) px, sigma ({:.3}, {:.3}) | fx {:+.1e} | rotation {:.4} deg | translation ({:+.2}, {:+.2}, {:+.2}) mm",
        k[(0, 2)] - kt[(0, 2)],
        k[(1, 2)] - kt[(1, 2)],
        b.sigma_k[2],
        b.sigma_k[3],
        k[(0, 0)] / kt[(0, 0)] - 1.0,
        dr.to_degrees(),
        dt.x,
        dt.y,
        dt.z
    )
}
