//! `oresight calibrate`: the cross-calibration of a calibration recording,
//! or the RGB intrinsics alone from a folder of photographs. Reads the
//! frames, runs `calib::rig`, writes the calibration file and the report.

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use image::GrayImage;
use oresight::calib::board::BoardSpec;
use oresight::calib::report::{
    cloud_overlay, missed_board_picture, residual_gain, residual_plot, view_picture, FROM_TOF,
    REPROJECTED,
};
use oresight::calib::rig::{detect_board, detect_view, solve_rig, RigCalibration, ViewDetection};
use oresight::calib::summary::{IntrinsicsFile, IntrinsicsSummary, RigSummary};
use oresight::calib::zhang::{calibrate_intrinsics, IntrinsicsEstimate, K3};
use oresight::calib::{write_calibration, CalibrationFile, Provenance};
use oresight::source::replay::ReplaySource;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// A calibration recording: frames of the board seen by both cameras,
    /// with a `[board]` section in recording.toml.
    #[arg(required_unless_present = "rgb_only", conflicts_with = "rgb_only")]
    pub recording: Option<PathBuf>,
    /// The calibration file to write (the daemon's `calibration` setting).
    /// With --rgb-only: the intrinsics, with no rig transform.
    #[arg(long, required_unless_present = "rgb_only")]
    pub out: Option<PathBuf>,
    /// Also write pictures of every view, the residuals and the ToF overlay here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Calibrate only the RGB intrinsics, from the PNG/JPEG files in this folder.
    #[arg(long, value_name = "IMAGES_DIR", requires = "board")]
    pub rgb_only: Option<PathBuf>,
    /// The board, KIND:COLSxROWS[:SPACING_MM] (e.g. acircles:4x11:20);
    /// for a recording it overrides its `[board]`.
    #[arg(long)]
    pub board: Option<String>,
    /// With --board: the circles are lighter than the board.
    #[arg(long, requires = "board")]
    pub light_circles: bool,
    /// Also write the figures as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// The sixth-order radial term: auto estimates it like OpenCV's default
    /// and fixes it at 0 when the views leave it looser than lenses differ
    /// (the report says so); estimated or fixed force one.
    #[arg(long, value_enum, default_value_t = K3Arg::Auto)]
    pub k3: K3Arg,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum K3Arg {
    Auto,
    Fixed,
    Estimated,
}

impl From<K3Arg> for K3 {
    fn from(k: K3Arg) -> K3 {
        match k {
            K3Arg::Auto => K3::Auto,
            K3Arg::Fixed => K3::Fixed,
            K3Arg::Estimated => K3::Estimated,
        }
    }
}

pub fn calibrate(a: &CalibrateArgs) -> Result<()> {
    let board = a
        .board
        .as_deref()
        .map(BoardSpec::parse)
        .transpose()
        .context("--board")?
        .map(|b| BoardSpec {
            dark_on_light: !a.light_circles,
            ..b
        });
    match (&a.rgb_only, &a.recording) {
        (Some(dir), _) => rgb_only(a, dir, board.expect("clap requires --board")),
        (None, Some(rec)) => recording(a, rec, board),
        (None, None) => {
            bail!("give a calibration RECORDING, or --rgb-only IMAGES_DIR --board SPEC")
        }
    }
}

fn image_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("--rgb-only {}: cannot read the folder", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
        })
        .collect();
    files.sort();
    if files.is_empty() {
        bail!(
            "--rgb-only {}: no PNG or JPEG files in the folder",
            dir.display()
        );
    }
    Ok(files)
}

fn rgb_only(a: &CalibrateArgs, dir: &Path, board: BoardSpec) -> Result<()> {
    let files = image_files(dir)?;
    let bar = super::progress::bar(Some(files.len() as u64), "detecting", "images");
    let start = Instant::now();
    let loaded: Vec<(PathBuf, Result<GrayImage, String>)> = files
        .par_iter()
        .map(|f| {
            let img = image::open(f)
                .map(|i| i.to_luma8())
                .map_err(|e| format!("cannot read the image: {e}"));
            bar.inc(1);
            (f.clone(), img)
        })
        .collect();
    bar.finish_and_clear();
    // All views must share one size: they are one camera.
    let size = loaded
        .iter()
        .find_map(|(_, i)| i.as_ref().ok().map(|i| i.dimensions()))
        .with_context(|| format!("--rgb-only {}: no image could be read", dir.display()))?;
    let dets: Vec<Result<oresight::calib::grid::GridDetection, String>> = loaded
        .par_iter()
        .map(|(_, img)| match img {
            Ok(i) if i.dimensions() != size => Err(format!(
                "{}x{} differs from the first image's {}x{}",
                i.width(),
                i.height(),
                size.0,
                size.1
            )),
            Ok(i) => detect_board(i, &board).map_err(|e| e.to_string()),
            Err(e) => Err(e.clone()),
        })
        .collect();
    let detect_s = start.elapsed().as_secs_f64();
    for ((f, _), d) in loaded.iter().zip(&dets) {
        if let Err(e) = d {
            eprintln!("{}: skipped: {e}", f.display());
        }
    }
    let views: Vec<Option<Vec<nalgebra::Point2<f64>>>> = dets
        .iter()
        .map(|d| d.as_ref().ok().map(|d| d.centres.clone()))
        .collect();
    let found = views.iter().filter(|v| v.is_some()).count();
    // No diameter is given for plain photographs: no centroid correction.
    let est = calibrate_intrinsics(&board.object_points(), &views, size, None, a.k3.into())
        .with_context(|| format!("{found} of {} images show the {board} board", files.len()))?;
    let total_s = start.elapsed().as_secs_f64();
    let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
    let text = intrinsics_text(&est, &names, found, size)
        + &format!("time: detection {detect_s:.2} s, total {total_s:.2} s\n");
    print!("{text}");
    if let Some(out) = &a.out {
        let file = IntrinsicsFile::of(&est, size, found, &board, utc_now());
        let body = format!(
            "# RGB intrinsics only (oresight calibrate --rgb-only): no rig transform.\n\
             # `oresight calibrate RECORDING` writes the full calibration file.\n{}",
            toml::to_string(&file)?
        );
        std::fs::write(out, body)
            .with_context(|| format!("--out {}: cannot write", out.display()))?;
        eprintln!("wrote {}", out.display());
    }
    if let Some(dir) = &a.report {
        std::fs::create_dir_all(dir).with_context(|| format!("--report {}", dir.display()))?;
        for (k, ((_, img), d)) in loaded.iter().zip(&dets).enumerate() {
            if let (Ok(img), Ok(d), Some(rep)) = (img, d, &est.reprojected[k]) {
                let pic = view_picture(img, &d.centres, d.radius_px, &[(rep, REPROJECTED)]);
                save(&pic, &dir.join(format!("view-{k:02}.png")))?;
            }
        }
        let res: Vec<_> = views
            .iter()
            .zip(&est.reprojected)
            .filter_map(|(v, r)| Some((v.clone()?, r.clone()?)))
            .collect();
        let gain = residual_gain(&res);
        save(&residual_plot(size, &res, gain), &dir.join("residuals.png"))?;
        std::fs::write(
            dir.join("report.txt"),
            format!("{text}\npictures: view-NN.png green rings = detected circle centres, red crosses = reprojected by the intrinsics; residuals.png residual vectors x{gain} (one colour per view)\n"),
        )?;
        eprintln!("report in {}", dir.display());
    }
    if let Some(j) = &a.json {
        let v = IntrinsicsSummary::of(&est, size, (found, files.len()), (detect_s, total_s));
        std::fs::write(j, serde_json::to_string_pretty(&v)?)
            .with_context(|| format!("--json {}", j.display()))?;
    }
    Ok(())
}

fn save(img: &image::RgbImage, path: &Path) -> Result<()> {
    img.save(path)
        .with_context(|| format!("cannot write {}", path.display()))
}

fn intrinsics_text(
    est: &IntrinsicsEstimate,
    names: &[String],
    found: usize,
    size: (u32, u32),
) -> String {
    let k = est.intrinsics.k;
    let s = &est.sigma;
    let d = est.intrinsics.dist.to_array();
    let mut t = format!(
        "{}\nRGB intrinsics ({}x{}, {found} of {} views, {} points)\n  fx {:.2} +- {:.2}   fy {:.2} +- {:.2}\n  cx {:.2} +- {:.2}   cy {:.2} +- {:.2}\n  dist k1 {:.5} +- {:.5}  k2 {:.5} +- {:.5}  p1 {:.6} +- {:.6}  p2 {:.6} +- {:.6}  k3 {:.5} +- {:.5}\n  RMS reprojection error {:.3} px\n  per view:",
        oresight::build_info::BUILD, size.0, size.1, names.len(), est.points_used,
        k[(0, 0)], s.fx, k[(1, 1)], s.fy, k[(0, 2)], s.cx, k[(1, 2)], s.cy,
        d[0], s.dist[0], d[1], s.dist[1], d[2], s.dist[2], d[3], s.dist[3], d[4], s.dist[4],
        est.rms_px
    );
    for (i, e) in est.view_rms_px.iter().enumerate() {
        match e {
            Some(e) => t += &format!(" {i}:{e:.3}"),
            None => t += &format!(" {i}:-"),
        }
    }
    t += "\n";
    for w in &est.warnings {
        t += &format!("  warning: {w}\n");
    }
    t
}

fn recording(a: &CalibrateArgs, rec: &Path, board: Option<BoardSpec>) -> Result<()> {
    let src = ReplaySource::open(rec, false, false)?;
    let meta = src.meta().clone();
    let spacing_given = a.board.as_deref().is_some_and(BoardSpec::has_spacing);
    let (board, radius_m) = match (board, &meta.board) {
        // --board without a spacing: the grid from the flag, the spacing
        // (which the translation scales with) from the recording.
        (Some(b), Some(m)) if !spacing_given => (BoardSpec { spacing_m: m.spacing_mm / 1000.0, ..b }, m.diameter_mm / 2000.0),
        (Some(_), None) if !spacing_given => bail!(
            "--board {}: a cross-calibration needs the spacing (KIND:COLSxROWS:SPACING_MM), and {} has no [board] to take it from",
            a.board.as_deref().unwrap_or_default(),
            src.layout().meta().display()
        ),
        (Some(b), m) => (b, m.as_ref().map_or(b.spacing_m / 4.0, |m| m.diameter_mm / 2000.0)),
        (None, Some(m)) => (
            BoardSpec::from_meta(&m.kind, m.cols, m.rows, m.spacing_mm, m.dark_on_light)
                .map_err(|e| anyhow::anyhow!("{}: [board]: {e}", src.layout().meta().display()))?,
            m.diameter_mm / 2000.0,
        ),
        (None, None) => bail!(
            "{}: no [board] section: this is not a calibration recording (or pass --board KIND:COLSxROWS:SPACING_MM)",
            src.layout().meta().display()
        ),
    };
    let size = (meta.rgb.camera.width, meta.rgb.camera.height);
    let factory = oresight::calib::Intrinsics::factory(&meta.tof);
    let entries = src.entries().to_vec();
    let bar = super::progress::bar(Some(entries.len() as u64), "detecting", "views");
    let start = Instant::now();
    let mut detect_s = 0.0;
    let views: Vec<(u64, Result<ViewDetection, String>)> = entries
        .par_iter()
        .map(|e| {
            let v = src.read(e).map_err(|e| e.to_string()).map(|pair| {
                let grey = image::DynamicImage::ImageRgb8(pair.rgb.image).to_luma8();
                let t = Instant::now();
                let d = detect_view(&grey, &pair.tof.decode(), &board, radius_m);
                (d, t.elapsed().as_secs_f64())
            });
            bar.inc(1);
            (e.index, v)
        })
        .collect::<Vec<_>>()
        .into_iter()
        .map(|(i, v)| {
            (
                i,
                v.map(|(d, t)| {
                    detect_s += t;
                    d
                }),
            )
        })
        .collect();
    bar.finish_and_clear();
    let mut usable = Vec::new();
    let mut index = Vec::new();
    for (i, v) in &views {
        match v {
            Err(e) => eprintln!("view {i}: skipped: {e}"),
            Ok(d) => {
                if let Err(e) = &d.rgb {
                    eprintln!("view {i}: {}", oresight::errors::chain(e));
                }
                if let Err(e) = &d.tof {
                    eprintln!("view {i}: {}", oresight::errors::chain(e));
                }
                usable.push(d.clone());
                index.push(*i);
            }
        }
    }
    let rig = solve_rig(&board, &usable, size, radius_m, a.k3.into(), factory).with_context(|| {
        format!(
            "{}: calibration failed ({} views read, {} with the board in the RGB image, {} in the ToF image)",
            rec.display(),
            usable.len(),
            usable.iter().filter(|v| v.rgb.is_ok()).count(),
            usable.iter().filter(|v| v.tof.is_ok()).count()
        )
    })?;
    let total_s = start.elapsed().as_secs_f64();
    let names: Vec<String> = index.iter().map(|i| format!("view {i}")).collect();
    let found = usable.iter().filter(|v| v.rgb.is_ok()).count();
    let mut text = intrinsics_text(&rig.intrinsics, &names, found, size);
    text += &rig_text(&rig, &index);
    text += &format!(
        "time: detection {:.3} s per view (mean, RGB + ToF), whole calibration {total_s:.2} s (with reading the recording)\n",
        detect_s / usable.len().max(1) as f64
    );
    print!("{text}");
    let mut file = CalibrationFile::from_calibration(&rig.calibration);
    file.provenance = Some(Provenance::of(&rig, &meta, &board, utc_now()));
    let out = a.out.as_ref().expect("clap requires --out");
    write_calibration(out, &file)?;
    eprintln!("wrote {}", out.display());
    if let Some(dir) = &a.report {
        // The views that were read, in the order `usable` holds them.
        let read: Vec<_> = entries
            .iter()
            .filter(|e| index.contains(&e.index))
            .cloned()
            .collect();
        write_report(dir, &src, &read, &usable, &rig, &board, &text)?;
        eprintln!("report in {}", dir.display());
    }
    if let Some(j) = &a.json {
        let per_view = detect_s / usable.len().max(1) as f64;
        let summary = RigSummary::of(&rig, &usable, per_view, total_s);
        std::fs::write(j, serde_json::to_string_pretty(&summary)?)
            .with_context(|| format!("--json {}", j.display()))?;
    }
    Ok(())
}

fn rig_text(rig: &RigCalibration, index: &[u64]) -> String {
    let t = rig.calibration.tof_to_rgb.translation.vector * 1000.0;
    let (r, p, y) = rig.calibration.tof_to_rgb.rotation.euler_angles();
    let b = &rig.bundle;
    let k = b.intrinsics.k;
    let d = b.intrinsics.dist;
    let mut s = format!(
        "Both cameras refined together (the calibration)\n  fx {:.2} +- {:.2}   fy {:.2} +- {:.2}\n  cx {:.2} +- {:.2}   cy {:.2} +- {:.2}\n  dist k1 {:.5}  k2 {:.5}  p1 {:.6}  p2 {:.6}  k3 {:.5} +- {:.5}\n  RMS: RGB circles {:.3} px, ToF circle centres {:.2} mm\n",
        k[(0, 0)], b.sigma_k[0], k[(1, 1)], b.sigma_k[1],
        k[(0, 2)], b.sigma_k[2], k[(1, 2)], b.sigma_k[3],
        d.k1, d.k2, d.p1, d.p2, d.k3, b.sigma_dist[4],
        b.rgb_rms_px, b.tof_rms_m * 1000.0
    );
    s += &format!(
        "ToF -> RGB ({} views with the board in both cameras, {} of {} correspondences inliers)\n  t = [{:.2}, {:.2}, {:.2}] mm  +- {:.2} mm\n  rotation (roll, pitch, yaw) = [{:.4}, {:.4}, {:.4}] deg  +- {:.4} deg\n  RMS of ToF centres in the RGB image {:.3} px\n  per view:",
        rig.pairs_used,
        rig.pnp.inliers.iter().filter(|i| **i).count(),
        rig.pnp.inliers.len(),
        t.x, t.y, t.z, rig.pnp.sigma_translation_mm,
        r.to_degrees(), p.to_degrees(), y.to_degrees(), rig.pnp.sigma_rotation_deg,
        rig.pnp.rms_px
    );
    for (k, e) in rig.view_pose_rms_px.iter().enumerate() {
        match e {
            Some(e) => s += &format!(" {}:{e:.3}", index[k]),
            None => s += &format!(" {}:-", index[k]),
        }
    }
    s += "\n";
    if let Some(l) = &rig.tof_lens {
        let k = l.rays.lens.k;
        let d = l.rays.lens.dist;
        s += &format!(
            "ToF lens (fitted to the cloud, {} pixels)\n  fx {:.2}  fy {:.2}  cx {:.2}  cy {:.2}\n  dist k1 {:.5}  k2 {:.5}  p1 {:.6}  p2 {:.6}  k3 {:.5}\n  fit residual {:.3} px RMS (worst view {:.3}), correction grid up to {:.3} px\n",
            l.rays.samples, k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)],
            d.k1, d.k2, d.p1, d.p2, d.k3,
            l.rays.rms_px, l.worst_rms_px, l.rays.correction_px()
        );
        if let Some((rms, worst)) = l.factory_px {
            s += &format!(
                "  factory lens against the fit: {rms:.3} px RMS, {worst:.3} px at worst\n"
            );
        }
    }
    for w in rig
        .warnings
        .iter()
        .filter(|w| !rig.intrinsics.warnings.contains(w))
    {
        s += &format!("  warning: {w}\n");
    }
    s
}

fn write_report(
    dir: &Path,
    src: &ReplaySource,
    entries: &[oresight::recording::FrameEntry],
    views: &[ViewDetection],
    rig: &RigCalibration,
    board: &BoardSpec,
    text: &str,
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("--report {}", dir.display()))?;
    let size = rig
        .calibration
        .image_size
        .expect("solve_rig sets the image size");
    let mut first_pair = None;
    for (k, (e, v)) in entries.iter().zip(views).enumerate() {
        let Ok(d) = &v.rgb else { continue };
        let pair = src.read(e)?;
        let grey = image::DynamicImage::ImageRgb8(pair.rgb.image.clone()).to_luma8();
        let mut marks: Vec<(&[nalgebra::Point2<f64>], image::Rgb<u8>)> = Vec::new();
        if let Some(r) = &rig.intrinsics.reprojected[k] {
            marks.push((r, REPROJECTED));
        }
        if let Some(r) = &rig.tof_reprojected[k] {
            marks.push((r, FROM_TOF));
        }
        save(
            &view_picture(&grey, &d.centres, d.radius_px, &marks),
            &dir.join(format!("view-{:02}.png", e.index)),
        )?;
        let ti = || oresight::calib::tof::intensity_image(&pair.tof.decode());
        if let (Some(g), Ok(_)) = (&v.tof_grid, &v.tof) {
            save(
                &view_picture(&ti(), &g.centres, g.radius_px, &[]),
                &dir.join(format!("tof-{:02}.png", e.index)),
            )?;
        } else if let (Some(expected), Some(lens)) =
            (rig.tof_centres_expected(board, k), &rig.tof_lens)
        {
            // The ToF circles are as wide as the RGB ones times the focal
            // lengths' ratio (both cameras see the board from one place).
            let radius = d.radius_px * lens.rays.lens.k[(0, 0)] / rig.calibration.rgb.k[(0, 0)];
            save(
                &missed_board_picture(&ti(), &expected, radius),
                &dir.join(format!("tof-{:02}-missed.png", e.index)),
            )?;
        }
        if first_pair.is_none() && rig.tof_reprojected[k].is_some() {
            first_pair = Some((pair, k));
        }
    }
    let res: Vec<_> = views
        .iter()
        .zip(&rig.intrinsics.reprojected)
        .filter_map(|(v, r)| Some((v.rgb.as_ref().ok()?.centres.clone(), r.clone()?)))
        .collect();
    let gain = residual_gain(&res);
    save(&residual_plot(size, &res, gain), &dir.join("residuals.png"))?;
    if let Some((p, k)) = first_pair {
        let cloud = p.tof.decode();
        let cal = &rig.calibration;
        save(
            &cloud_overlay(&p.rgb.image, &cloud, cal, None),
            &dir.join("tof-overlay.jpg"),
        )?;
        if let Ok(d) = &views[k].rgb {
            let m = 2.0 * d.step_px;
            let (lo, hi) = d
                .centres
                .iter()
                .fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), c| {
                    (
                        [lo[0].min(c.x), lo[1].min(c.y)],
                        [hi[0].max(c.x), hi[1].max(c.y)],
                    )
                });
            let region = [lo[0] - m, lo[1] - m, hi[0] + m, hi[1] + m];
            save(
                &cloud_overlay(&p.rgb.image, &cloud, cal, Some(region)),
                &dir.join("tof-overlay-board.png"),
            )?;
        }
    }
    std::fs::write(
        dir.join("report.txt"),
        format!("{text}\npictures: view-NN.png green rings = detected circle centres, red crosses = reprojected by the intrinsics, blue crosses = ToF centres mapped by the rig; tof-NN.png the ToF detections; tof-NN-missed.png, for a view whose ToF board was not found, orange rings where the calibration puts its circles; residuals.png residual vectors x{gain} (one colour per view); tof-overlay.jpg the ToF cloud of one view on its RGB image (magenta = what the ToF saw dark, i.e. the circles; the rest by depth, blue near, red far); tof-overlay-board.png the same enlarged on the board.\n"),
    )?;
    Ok(())
}

/// Now in UTC as RFC 3339, to the second.
fn utc_now() -> String {
    humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string()
}
