//! Cross-calibration: circle-grid detection on real photographs and on
//! simulated views, RGB-only calibration against OpenCV's reference figures,
//! and `oresight calibrate` end to end on a simulated calibration recording
//! scored against its true rig.

mod common;

use common::{evaluate_json, oresight, root, simulated_calibration};
use nalgebra::{Point2, Point3};
use oresight::calib::board::BoardSpec;
use oresight::calib::grid::GridError;
use oresight::calib::rig::{detect_board, detect_view};
use oresight::frame::{TofFrame, TofScale};
use oresight::sim::{self, board::Board, board::BoardKind, Rig};
use std::path::PathBuf;

fn real(dir: &str) -> PathBuf {
    root().join("tests/data/real-calib").join(dir)
}

fn grey(path: &std::path::Path) -> image::GrayImage {
    image::open(path).unwrap().to_luma8()
}

#[test]
fn every_real_photograph_shows_its_board() {
    let sets: [(&str, &[(&str, &str)]); 3] = [
        ("acircles_4x11_1280x720", &[("grid_", "acircles:4x11")]),
        ("opencv_circles", &[("circles", "circles:7x7")]),
        (
            "opencv_asymmetric_circles_640x480",
            &[
                ("acircles1", "acircles:7x13"),
                ("acircles2", "acircles:7x13"),
                ("acircles3", "acircles:7x13"),
                ("acircles4", "acircles:5x5"),
                ("acircles5", "acircles:5x5"),
                ("acircles6", "acircles:5x5"),
                ("acircles7", "acircles:3x9"),
                ("acircles8", "acircles:3x9"),
                ("acircles9", "acircles:3x9"),
            ],
        ),
    ];
    let mut seen = 0;
    for (dir, boards) in sets {
        for entry in std::fs::read_dir(real(dir)).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().to_string();
            let Some((_, spec)) = boards.iter().find(|(p, _)| name.starts_with(p)) else {
                continue;
            };
            let board = BoardSpec::parse(spec).unwrap();
            let d = detect_board(&grey(&path), &board).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(d.centres.len(), board.len());
            // In board order, neighbours along a row are one lattice step
            // apart: a scrambled order would break this.
            let step = d.step_px;
            for (k, c) in d.centres.iter().enumerate() {
                let l = board.cells()[k];
                let h = d.homography.apply(&Point2::new(l.0 as f64, l.1 as f64));
                assert!(
                    (h - c).norm() < 0.3 * step,
                    "{name}: circle {k} is off its lattice place"
                );
            }
            seen += 1;
        }
    }
    assert_eq!(seen, 10 + 14 + 9, "every photograph was looked at");
}

#[test]
fn light_circles_on_a_dark_board_are_found_too() {
    let dark = BoardSpec::parse("acircles:4x11").unwrap();
    let light = BoardSpec {
        dark_on_light: false,
        ..dark
    };
    for n in ["grid_01.png", "grid_05.png"] {
        let mut img = grey(&real("acircles_4x11_1280x720").join(n));
        image::imageops::invert(&mut img);
        let d = detect_board(&img, &light).unwrap_or_else(|e| panic!("{n} inverted: {e}"));
        let original = detect_board(&grey(&real("acircles_4x11_1280x720").join(n)), &dark).unwrap();
        assert_eq!(d.centres.len(), light.len(), "{n}: every circle");
        assert_eq!(original.centres.len(), dark.len(), "{n}: every circle");
        for (a, b) in d.centres.iter().zip(&original.centres) {
            assert!((a - b).norm() < 0.05, "{n}: {a:?} against {b:?}");
        }
        assert!(
            detect_board(&img, &dark).is_err(),
            "{n}: dark circles found on an inverted board"
        );
    }
}

#[test]
fn a_picture_without_a_board_is_not_found() {
    // The lower-left of a real photograph: a room, a hand, no board.
    let img = grey(&real("opencv_circles").join("circles14.png"));
    let crop = image::imageops::crop_imm(&img, 0, 240, 320, 240).to_image();
    let e = detect_board(&crop, &BoardSpec::parse("circles:7x7").unwrap()).unwrap_err();
    assert!(matches!(e, GridError::NotFound(_)), "{e}");
    // A simulated winze floor with rocks.
    let rig = Rig::from_seed(1, 5.0);
    let frame = sim::simulate_scene_frame(&rig, &sim::SceneParams::default(), 2, 0);
    let floor = image::DynamicImage::ImageRgb8(frame.pair.rgb).to_luma8();
    for spec in ["circles:7x5", "acircles:4x11"] {
        let e = detect_board(&floor, &BoardSpec::parse(spec).unwrap()).unwrap_err();
        assert!(matches!(e, GridError::NotFound(_)), "{spec}: {e}");
    }
}

#[test]
fn rgb_only_calibration_of_real_photographs_matches_opencv() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("r.json");
    let out = dir.path().join("intrinsics.toml");
    let report = dir.path().join("report");
    let images = real("acircles_4x11_1280x720");
    let o = oresight(&[
        "calibrate",
        "--rgb-only",
        images.to_str().unwrap(),
        "--board",
        "acircles:4x11:20",
        "--k3",
        "estimated",
        "--json",
        json.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    assert!(o.ok, "{}", o.stderr);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    // OpenCV 5.1 on the same photographs: all 10 views, RMS 0.355 px,
    // fx 985.8, sigmas about 27 (fx), 25 (fy), 5 (cx), 22 (cy) px.
    assert_eq!(v["views_found"], 10);
    let rms = v["rms_px"].as_f64().unwrap();
    assert!(rms <= 0.356, "RMS {rms} px is worse than OpenCV's 0.355");
    let fx = v["K"][0][0].as_f64().unwrap();
    assert!(
        (fx - 985.8).abs() < 27.0,
        "fx {fx} is more than one of OpenCV's sigmas from its estimate"
    );
    let s = &v["sigma"];
    for (k, cv) in [("fx", 27.0), ("fy", 25.0), ("cx", 5.0), ("cy", 22.0)] {
        let sig = s[k].as_f64().unwrap();
        assert!(
            sig > 0.7 * cv && sig < 1.3 * cv,
            "sigma {k} = {sig}, OpenCV's is about {cv}"
        );
    }
    let warnings = v["warnings"].to_string();
    assert!(
        warnings.contains("focal length poorly determined"),
        "{warnings}"
    );
    assert!(
        o.stdout.contains("fx") && o.stdout.contains("+-"),
        "the report prints sigmas: {}",
        o.stdout
    );
    let file = std::fs::read_to_string(&out).unwrap();
    assert!(
        file.contains("K = [[") && file.contains("[sigma]"),
        "{file}"
    );
    assert!(report.join("residuals.png").is_file() && report.join("view-09.png").is_file());
}

#[test]
fn rgb_only_bad_input_is_named_and_not_fatal() {
    let dir = tempfile::tempdir().unwrap();
    let images = dir.path().join("imgs");
    std::fs::create_dir(&images).unwrap();
    let o = oresight(&[
        "calibrate",
        "--rgb-only",
        images.to_str().unwrap(),
        "--board",
        "acircles:4x11",
    ]);
    assert!(!o.ok && o.stderr.contains("no PNG or JPEG"), "{}", o.stderr);
    // Two good photographs and a corrupt one: the corrupt one is named and
    // skipped, and two views are too few.
    for n in ["grid_01.png", "grid_02.png"] {
        std::fs::copy(real("acircles_4x11_1280x720").join(n), images.join(n)).unwrap();
    }
    std::fs::write(images.join("grid_03.png"), b"\x89PNG\r\n\x1a\nnot really").unwrap();
    let o = oresight(&[
        "calibrate",
        "--rgb-only",
        images.to_str().unwrap(),
        "--board",
        "acircles:4x11",
    ]);
    assert!(!o.ok, "two views calibrated");
    assert!(
        o.stderr.contains("grid_03.png") && o.stderr.contains("skipped"),
        "{}",
        o.stderr
    );
    assert!(o.stderr.contains("at least 3 views"), "{}", o.stderr);
    let o = oresight(&[
        "calibrate",
        "--rgb-only",
        images.to_str().unwrap(),
        "--board",
        "hexagons:4x11",
    ]);
    assert!(!o.ok && o.stderr.contains("hexagons:4x11"), "{}", o.stderr);
    // A scene recording is not a calibration recording.
    let rec = common::sim_recording();
    let o = oresight(&[
        "calibrate",
        rec.to_str().unwrap(),
        "--out",
        dir.path().join("c.toml").to_str().unwrap(),
    ]);
    assert!(
        !o.ok && o.stderr.contains("[board]") && o.stderr.contains("recording.toml"),
        "{}",
        o.stderr
    );
}

/// A simulated 640x480 ToF frame as the calibration reads it.
fn simulated_cloud(raw: Vec<oresight::frame::Abcy>) -> oresight::frame::TofCloud {
    TofFrame {
        frame_id: 0,
        ts_ns: 0,
        width: 640,
        height: 480,
        raw,
        scale: TofScale::default(),
    }
    .decode()
}

#[test]
fn simulated_views_are_detected_in_board_order_in_both_cameras() {
    let rig = Rig::from_seed(4, 5.0);
    for kind in [BoardKind::Circles, BoardKind::Acircles] {
        let sboard = Board::standard(kind);
        let spec = BoardSpec::from_meta(
            kind.name(),
            sboard.cols,
            sboard.rows,
            sboard.spacing_m * 1000.0,
            true,
        )
        .unwrap();
        let pose = sim::board::poses(&sboard, &rig, 3, sim::board::DISTANCE_M, 11)[2];
        let view = sim::simulate_calibration_view(
            &rig,
            &sboard,
            pose,
            sim::render::Look::calibration(),
            11,
            2,
        );
        let truth: Vec<Point3<f64>> = spec
            .object_points()
            .iter()
            .map(|o| pose * Point3::new(o.x, o.y, 0.0))
            .collect();
        let grey = image::DynamicImage::ImageRgb8(view.pair.rgb).to_luma8();
        let d = detect_board(&grey, &spec).unwrap();
        assert_eq!(d.centres.len(), truth.len(), "{kind:?}: every RGB circle");
        for (k, (c, t)) in d.centres.iter().zip(&truth).enumerate() {
            let px = rig.calibration.rgb.project(t).unwrap();
            assert!(
                (c - px).norm() < 0.5,
                "{kind:?} RGB circle {k}: {c:?} against {px:?}"
            );
        }
        let tof = simulated_cloud(view.pair.tof);
        let dt = detect_board(&oresight::calib::tof::intensity_image(&tof), &spec).unwrap();
        assert_eq!(dt.centres.len(), truth.len(), "{kind:?}: every ToF circle");
        let to_tof = rig.calibration.tof_to_rgb.inverse();
        for (k, (c, t)) in dt.centres.iter().zip(&truth).enumerate() {
            let q = to_tof * t;
            let px = rig.tof_pixel(&q).unwrap();
            assert!(
                (c - px).norm() < 0.6,
                "{kind:?} ToF circle {k}: {c:?} against {px:?}"
            );
        }
    }
}

/// `oresight evaluate`'s figures for calibration file `cal` against the
/// truth of the simulated recording `rec`.
fn calibration_score(rec: &std::path::Path, cal: &std::path::Path) -> serde_json::Value {
    let truth = rec.join("truth/calibration.toml");
    let json = cal.with_extension("score.json");
    let args = [
        "--calibration-truth",
        truth.to_str().unwrap(),
        "--calibration",
        cal.to_str().unwrap(),
    ];
    evaluate_json(&args, &json).0
}

#[test]
fn calibrate_recovers_the_simulated_rig() {
    let dir = tempfile::tempdir().unwrap();
    let rec = simulated_calibration(dir.path(), "calib", "--views 8 --seed 3 --rig-seed 2");
    let cal = dir.path().join("calibration.toml");
    let report = dir.path().join("report");
    let json = dir.path().join("c.json");
    let o = oresight(&[
        "calibrate",
        rec.to_str().unwrap(),
        "--out",
        cal.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(o.ok, "{}", o.stderr);
    let c = oresight::calib::load_calibration(&cal).expect("the written file loads");
    assert_eq!(c.image_size, Some((2048, 1536)));
    let text = std::fs::read_to_string(&cal).unwrap();
    for key in [
        "rms_px",
        "rig_rms_px",
        "views_used",
        "created",
        "rgb_serial",
        "build = \"oresight ",
        "[sigma]",
    ] {
        assert!(text.contains(key), "{key} missing from\n{text}");
    }
    for f in [
        "residuals.png",
        "tof-overlay.jpg",
        "view-00.png",
        "report.txt",
    ] {
        assert!(report.join(f).is_file(), "report lacks {f}");
    }
    let s = calibration_score(&rec, &cal);
    // The rig's ToF lens is distorted. Pinhole rays fitted to its cloud
    // (builds before commit 08a68a3) gave 11.9 mm, 0.14 deg and 3.3 px of overlay
    // here; the lens fit and the joint refinement give 0.38 mm, 0.032 deg
    // and 0.08 px from 8 views, all found in both cameras. The principal
    // point is 1.07 px off on this rig (reported sigma 0.24 px per axis):
    // an open finding of issue 28, so its bound is loose.
    let rot = s["rotation_err_deg"].as_f64().unwrap();
    let t = s["translation_err_mm"].as_f64().unwrap();
    let fx = s["fx_rel_err"].as_f64().unwrap();
    let pp = s["principal_point_err_px"].as_f64().unwrap();
    assert!(rot < 0.05, "rotation error {rot} deg");
    assert!(t < 1.5, "translation error {t} mm");
    assert!(fx < 5e-4, "fx relative error {fx}");
    assert!(pp < 1.5, "principal point error {pp} px");
    let misalignment = s["misalignment_rms_px"].as_array().unwrap();
    assert_eq!(misalignment.len(), 3, "3, 4.5 and 6 m: {s}");
    for m in misalignment {
        let px = m[1].as_f64().unwrap();
        assert!(px < 0.3, "misalignment {px} px at {} m", m[0]);
    }
    // The ToF lens came from the cloud: the simulator's own lens.
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let lens = &j["tof_lens"];
    let truth_lens = Rig::from_seed(2, 5.0).tof;
    let (k, d) = (truth_lens.k, truth_lens.dist);
    let near = |key: &str, want: f64, tol: f64| {
        let got = lens[key].as_f64().unwrap();
        assert!(
            (got - want).abs() < tol,
            "ToF {key} {got} against {want}: {lens}"
        );
    };
    near("fx", k[(0, 0)], 0.1);
    near("fy", k[(1, 1)], 0.1);
    near("cx", k[(0, 2)], 0.05);
    near("cy", k[(1, 2)], 0.05);
    assert!(
        (lens["dist"][0].as_f64().unwrap() - d.k1).abs() < 2e-3,
        "{lens} k1 {}",
        d.k1
    );
    assert!(lens["fit_rms_px"].as_f64().unwrap() < 0.05, "{lens}");
    assert!(
        lens["factory_rms_px"].is_null(),
        "no factory lens recorded: {lens}"
    );
    let text = std::fs::read_to_string(report.join("report.txt")).unwrap();
    assert!(text.contains("ToF lens (fitted to the cloud"), "{text}");
    // A recorded factory lens is compared with the fit: the true one
    // agrees, one with its centre 3 px off is named in a warning.
    for (shift, agrees) in [(0.0, true), (3.0, false)] {
        let with = dir.path().join(format!("factory-{shift}"));
        common::copy_dir(&rec, &with);
        let meta_path = with.join("recording.toml");
        let mut meta: toml::Table = std::fs::read_to_string(&meta_path)
            .unwrap()
            .parse()
            .unwrap();
        let tof = meta["tof"].as_table_mut().unwrap();
        let arr =
            |v: &[f64]| toml::Value::Array(v.iter().map(|x| toml::Value::Float(*x)).collect());
        tof.insert("calib_focal_length_px".into(), arr(&[k[(0, 0)], k[(1, 1)]]));
        tof.insert(
            "calib_optical_center_px".into(),
            arr(&[k[(0, 2)] + shift, k[(1, 2)]]),
        );
        tof.insert("calib_lens_distortion".into(), arr(&d.to_array()));
        std::fs::write(&meta_path, toml::to_string(&meta).unwrap()).unwrap();
        let fj = dir.path().join(format!("factory-{shift}.json"));
        let o = oresight(&[
            "calibrate",
            with.to_str().unwrap(),
            "--out",
            dir.path()
                .join(format!("factory-{shift}.toml"))
                .to_str()
                .unwrap(),
            "--json",
            fj.to_str().unwrap(),
        ]);
        assert!(o.ok, "{}", o.stderr);
        let j: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&fj).unwrap()).unwrap();
        let rms = j["tof_lens"]["factory_rms_px"].as_f64().unwrap();
        let warned = o.stdout.contains("factory lens differs");
        if agrees {
            assert!(
                rms < 0.05 && !warned,
                "true factory lens: {rms} px\n{}",
                o.stdout
            );
        } else {
            assert!(
                (rms - 3.0).abs() < 0.2 && warned,
                "shifted factory lens: {rms} px\n{}",
                o.stdout
            );
        }
    }
    // A view whose image is corrupt is named and skipped; the others still
    // calibrate, and the report's pictures keep their view numbers.
    let damaged = dir.path().join("damaged");
    common::copy_dir(&rec, &damaged);
    std::fs::write(
        damaged.join("rgb/000002.png"),
        b"\x89PNG\r\n\x1a\ncut short",
    )
    .unwrap();
    // View 4's ToF intensity blanked: its board is there in RGB but not in
    // the ToF image, and the report shows where the calibration puts it.
    let tof4 = damaged.join("tof/000004.png");
    let mut cloud = image::open(&tof4).unwrap().to_rgba16();
    for p in cloud.pixels_mut() {
        p[3] = 400;
    }
    cloud.save(&tof4).unwrap();
    let rep2 = dir.path().join("report2");
    let o = oresight(&[
        "calibrate",
        damaged.to_str().unwrap(),
        "--out",
        dir.path().join("d.toml").to_str().unwrap(),
        "--report",
        rep2.to_str().unwrap(),
    ]);
    assert!(o.ok, "{}", o.stderr);
    assert!(
        o.stderr.contains("view 2: skipped") && o.stderr.contains("000002.png"),
        "{}",
        o.stderr
    );
    assert!(!rep2.join("view-02.png").exists() && rep2.join("view-03.png").is_file());
    assert!(o.stderr.contains("view 4: ToF"), "{}", o.stderr);
    assert!(!rep2.join("tof-04.png").exists() && rep2.join("tof-03.png").is_file());
    let missed = image::open(rep2.join("tof-04-missed.png"))
        .unwrap()
        .to_rgb8();
    let rings = missed.pixels().filter(|p| p.0 == [255, 170, 0]).count();
    assert!(rings > 35 * 10, "{rings} pixels of the orange rings");
    // A calibration with too few usable views says how many it had.
    let short = dir.path().join("short");
    common::copy_dir(&rec, &short);
    let csv = std::fs::read_to_string(short.join("frames.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().take(3).collect();
    std::fs::write(short.join("frames.csv"), lines.join("\n") + "\n").unwrap();
    let o = oresight(&[
        "calibrate",
        short.to_str().unwrap(),
        "--out",
        dir.path().join("x.toml").to_str().unwrap(),
    ]);
    assert!(
        !o.ok && o.stderr.contains("at least 3 views"),
        "{}",
        o.stderr
    );
}

/// Site-quality views (boards 2.5-5 m away, dim, soft) leave the image
/// corners empty, and a free k3 then lands far from the lens's: on this
/// recording 0.058 +- 0.016 against the true -0.012, bending the overlay
/// 0.9 px off. The default fixes it at 0 there, says so, and the overlay
/// comes back within the 0.3 px target; forcing the estimate does not.
#[test]
fn site_views_that_leave_k3_loose_calibrate_with_it_fixed() {
    let dir = tempfile::tempdir().unwrap();
    let rec = simulated_calibration(
        dir.path(),
        "site",
        "--views 10 --board circles --seed 21 --rig-seed 6 --site",
    );
    let worst_overlay = |k3: Option<&str>| {
        let cal = dir.path().join(format!("{k3:?}.toml"));
        let mut args = vec![
            "calibrate",
            rec.to_str().unwrap(),
            "--out",
            cal.to_str().unwrap(),
        ];
        args.extend(k3.iter().flat_map(|k| ["--k3", *k]));
        let o = oresight(&args);
        assert!(o.ok, "{}", o.stderr);
        let worst = calibration_score(&rec, &cal)["misalignment_rms_px"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| m[1].as_f64().unwrap())
            .fold(0.0, f64::max);
        (worst, o.stdout)
    };
    let (auto, report) = worst_overlay(None);
    assert!(report.contains("k3 fixed at 0"), "{report}");
    // Far, dim boards: their sigmas say the centre is not known to 0.3 px.
    assert!(
        report.contains("principal point is poorly determined"),
        "{report}"
    );
    assert!(auto < 0.3, "overlay {auto} px with the default\n{report}");
    let (estimated, report) = worst_overlay(Some("estimated"));
    assert!(
        estimated > 0.3 && report.contains("k3 is poorly determined"),
        "overlay {estimated} px with k3 estimated\n{report}"
    );
}

/// A far, tilted board: its circles are two or three ToF pixels across,
/// and the site recording lost such views (view 0 of `simulate calibration
/// --seed 2 --rig-seed 2 --board acircles`, which older builds lost too). Every circle must
/// be found where the rig's lens puts it, measured on the ToF's own pixels.
#[test]
fn a_far_tilted_board_is_found_whole_in_the_tof_image() {
    let rig = Rig::from_seed(2, 5.0);
    let sboard = Board::standard(BoardKind::Acircles);
    let spec = BoardSpec::parse("acircles:4x11:40").unwrap();
    let pose = sim::board::poses(&sboard, &rig, 1, sim::board::DISTANCE_M, 2)[0];
    let view =
        sim::simulate_calibration_view(&rig, &sboard, pose, sim::render::Look::calibration(), 2, 0);
    let tof = simulated_cloud(view.pair.tof);
    let d = detect_board(&oresight::calib::tof::intensity_image(&tof), &spec)
        .expect("the whole board in the ToF image");
    assert!(d.radius_px < 1.6, "a far board: radius {} px", d.radius_px);
    let to_tof = rig.calibration.tof_to_rgb.inverse();
    let truth: Vec<Point2<f64>> = sboard
        .centres()
        .iter()
        .map(|c| {
            rig.tof_pixel(&(to_tof * (pose * Point3::new(c.x, c.y, 0.0))))
                .unwrap()
        })
        .collect();
    let worst = d
        .centres
        .iter()
        .zip(&truth)
        .map(|(c, t)| (c - t).norm())
        .fold(0.0, f64::max);
    let rms = (d
        .centres
        .iter()
        .zip(&truth)
        .map(|(c, t)| (c - t).norm_squared())
        .sum::<f64>()
        / truth.len() as f64)
        .sqrt();
    // Found in the doubled image, measured on the camera's own pixels:
    // 0.13 px RMS, 0.30 px at worst; the doubled image's own centroids
    // were 0.24 and 0.45 px off.
    assert!(
        worst < 0.4 && rms < 0.18,
        "circles {rms} px RMS, {worst} px at worst, from where the lens puts them"
    );
}

/// A board 1.5-2 m below lamps set for a floor 5 m away is overexposed:
/// its white clips around every circle, and the view says so. The same
/// view at 0.3 of the light does not.
#[test]
fn an_overexposed_board_is_named_and_a_dimmer_one_is_not() {
    let rig = Rig::from_seed(3, 5.0);
    let sboard = Board::standard(BoardKind::Circles);
    let spec = BoardSpec::parse("circles:7x5:60").unwrap();
    let pose = sim::board::poses(&sboard, &rig, 1, 1.5..2.0, 3)[0];
    let clipped = |gain: f64| {
        let mut look = sim::render::Look::calibration();
        look.gain *= gain;
        let view = sim::simulate_calibration_view(&rig, &sboard, pose, look, 3, 0);
        let grey = image::DynamicImage::ImageRgb8(view.pair.rgb).to_luma8();
        let full = grey.pixels().filter(|p| p[0] == 255).count();
        let v = detect_view(&grey, &simulated_cloud(view.pair.tof), &spec, 0.015);
        assert!(v.rgb.is_ok(), "gain {gain}: the board is found");
        (v.rgb_clipped, full)
    };
    let (bright, full) = clipped(1.0);
    assert!(full > 10_000, "the near board clips: {full} pixels at 255");
    assert_eq!(bright, spec.len(), "every circle's white clips");
    let (dim, full) = clipped(0.3);
    assert_eq!((dim, full), (0, 0), "0.3 of the light clips nothing");
}
