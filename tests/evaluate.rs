//! `oresight evaluate` on the committed recording: the truth scored as a
//! prediction is perfect; an all-floor prediction scores zero; one that
//! loses the piles to the floor scores perfect ore outlines and poor piles.

mod common;

use common::*;
use oresight::recording::{self, Layout};
use oresight::result::{FloorResult, FrameResult, RegionResult, RockClass, SCHEMA};

/// Writes a results file and label directory from the truth itself, keeping
/// the instances of the classes `keep` says (the rest become floor).
fn predict_from_truth(
    dir: &std::path::Path,
    keep: fn(&str) -> bool,
) -> (std::path::PathBuf, std::path::PathBuf) {
    let layout = Layout::new(sim_recording());
    let res = dir.join("r.jsonl");
    let lab = dir.join("lab");
    std::fs::create_dir_all(&lab).unwrap();
    let mut lines = String::new();
    for e in recording::read_frames_csv(&layout).unwrap() {
        let t = recording::read_truth(&layout, e.index).unwrap();
        let mut img = recording::read_label_png(&layout.truth_labels(e.index)).unwrap();
        let floor = t.floor.clone().unwrap();
        let dropped: Vec<u32> = t
            .instances
            .iter()
            .filter(|i| !keep(&i.class))
            .map(|i| i.id)
            .collect();
        img.pixels_mut().for_each(|p| {
            if dropped.contains(&(p.0[0] as u32)) {
                p.0[0] = 0
            }
        });
        let regions: Vec<RegionResult> = t
            .instances
            .iter()
            .filter(|i| keep(&i.class))
            .map(|i| RegionResult {
                id: i.id,
                class: if i.class == "ore" {
                    RockClass::Ore
                } else {
                    RockClass::Pile
                },
                area_px: 0,
                bbox_px: [0; 4],
                centroid_px: [0.0; 2],
                points: 0,
                height_m: i.height_m,
                centroid_m: i.centroid_m,
                size_m: [0.0; 3],
                volume_m3: i.volume_m3,
                crack_point_m: i.centroid_m,
                edge_short_ratio: None,
                relief_ratio: None,
                tops: None,
                confidence: 1.0,
                crack_normal: None,
                passes_grizzly: None,
            })
            .collect();
        img.save(lab.join(format!("{:06}.png", e.index))).unwrap();
        let r = FrameResult {
            schema: SCHEMA.into(),
            build: String::new(),
            frame: e.index,
            rgb_ts_ns: e.rgb_ts_ns,
            tof_ts_ns: e.tof_ts_ns,
            latency_ms: 1.0,
            floor: Some(FloorResult {
                normal: floor.normal,
                d_m: floor.d_m,
                rms_m: 0.0,
            }),
            regions,
            warnings: Vec::new(),
            no_depth: Vec::new(),
        };
        lines.push_str(&serde_json::to_string(&r).unwrap());
        lines.push('\n');
    }
    std::fs::write(&res, lines).unwrap();
    (res, lab)
}

/// `oresight evaluate` of a results file and label directory against the
/// committed recording's truth; the report is written into `dir`.
fn score(
    dir: &std::path::Path,
    res: &std::path::Path,
    lab: &std::path::Path,
) -> (serde_json::Value, Output) {
    let rec = sim_recording();
    evaluate_json(
        &[
            "--recording",
            rec.to_str().unwrap(),
            "--results",
            res.to_str().unwrap(),
            "--labels",
            lab.to_str().unwrap(),
        ],
        &dir.join("report.json"),
    )
}

fn evaluate(dir: &std::path::Path, keep: fn(&str) -> bool) -> serde_json::Value {
    let (res, lab) = predict_from_truth(dir, keep);
    let (report, out) = score(dir, &res, &lab);
    assert!(
        out.stdout.contains("overall over 3 frames"),
        "{}",
        out.stdout
    );
    report
}

#[test]
fn truth_against_itself_is_perfect() {
    let tmp = tempfile::tempdir().unwrap();
    let o = evaluate(tmp.path(), |_| true)["overall"].clone();
    assert!(
        (o["mean_ari"].as_f64().unwrap() - 1.0).abs() < 1e-9,
        "ARI {}",
        o["mean_ari"]
    );
    assert!(
        o["mean_vi_bits"].as_f64().unwrap() < 1e-9,
        "VI {}",
        o["mean_vi_bits"]
    );
    assert_eq!(o["ore_f1"], 1.0);
    assert_eq!(o["pile_f1"], 1.0);
    assert_eq!(o["class_accuracy"], 1.0);
    assert_eq!(o["mean_regions_per_rock"], 1.0);
    assert_eq!(o["mean_largest_region_cover"], 1.0);
    assert_eq!(o["mean_boundary_recall"], 1.0);
    assert!((o["mean_iou_matched_ore"].as_f64().unwrap() - 1.0).abs() < 1e-12);
    for k in [
        "ore_height_mae_m",
        "ore_volume_mean_rel_err",
        "ore_centroid_mean_err_m",
        "ore_centroid_floor_mean_err_m",
        "floor_mean_angle_deg",
        "floor_mean_dist_m",
    ] {
        assert!(o[k].as_f64().unwrap().abs() < 1e-6, "{k} = {}", o[k]);
    }
    assert!(
        o["ore"]["truth"].as_u64().unwrap() >= 10,
        "the recording has ore to score"
    );
}

#[test]
fn all_floor_prediction_scores_zero() {
    let tmp = tempfile::tempdir().unwrap();
    let o = evaluate(tmp.path(), |_| false)["overall"].clone();
    assert!(
        o["mean_ari"].as_f64().unwrap().abs() < 1e-9,
        "ARI {}",
        o["mean_ari"]
    );
    assert_eq!(o["ore_f1"], 0.0);
    assert_eq!(o["pile_f1"], 0.0);
    assert_eq!(o["matched"], 0);
    assert_eq!(o["mean_regions_per_rock"], 0.0);
    assert_eq!(o["mean_largest_region_cover"], 0.0);
    assert_eq!(o["mean_boundary_recall"], 0.0);
}

#[test]
fn outlines_are_scored_per_class() {
    let tmp = tempfile::tempdir().unwrap();
    let o = evaluate(tmp.path(), |class| class == "ore")["overall"].clone();
    let (ore, pile) = (&o["ore_outlines"], &o["pile_outlines"]);
    assert_eq!(ore["regions_per_rock"], 1.0);
    assert_eq!(ore["largest_region_cover"], 1.0);
    assert_eq!(ore["boundary_recall"], 1.0);
    assert_eq!(pile["regions_per_rock"], 0.0);
    assert_eq!(pile["largest_region_cover"], 0.0);
    // Only where a pile touches an ore rock does a predicted boundary
    // remain on its outline.
    let pile_recall = pile["boundary_recall"].as_f64().unwrap();
    assert!(pile_recall < 0.5, "pile recall {pile_recall}");
    let all = o["mean_boundary_recall"].as_f64().unwrap();
    assert!(pile_recall < all && all < 1.0, "all {all}");
    assert_eq!(o["pile_f1"], 0.0);
}

#[test]
fn calibration_truth_against_itself_scores_zero_error() {
    let cal = root().join("config/calibration.toml");
    let out = oresight(&[
        "evaluate",
        "--calibration-truth",
        cal.to_str().unwrap(),
        "--calibration",
        cal.to_str().unwrap(),
    ]);
    assert!(out.ok, "{}", out.stderr);
    assert!(
        out.stdout.contains("rotation error      0.0000 deg"),
        "{}",
        out.stdout
    );
    assert!(
        out.stdout
            .contains("ToF points at 4.5 m: RMS misalignment 0.000 px"),
        "{}",
        out.stdout
    );
}

#[test]
fn evaluate_without_inputs_says_what_it_needs() {
    let out = oresight(&["evaluate"]);
    assert!(!out.ok);
    assert!(
        out.stderr.contains("--recording") && out.stderr.contains("--calibration-truth"),
        "{}",
        out.stderr
    );
}

/// The edge-length feature, measured on the true instances of the
/// committed recording, separates ore from piles.
#[test]
fn edge_feature_separates_ore_from_piles() {
    let rec = sim_recording();
    let tmp = tempfile::tempdir().unwrap();
    let labels = tmp.path().join("lab");
    let out = oresight(&[
        "segment",
        rec.to_str().unwrap(),
        "--labels-out",
        labels.to_str().unwrap(),
    ]);
    assert!(out.ok, "{}", out.stderr);
    let out = oresight(&[
        "evaluate",
        "--recording",
        rec.to_str().unwrap(),
        "--labels",
        labels.to_str().unwrap(),
        "--edge-feature",
    ]);
    assert!(out.ok, "{}", out.stderr);
    let line = out
        .stdout
        .lines()
        .find(|l| l.contains("balanced accuracy"))
        .unwrap_or_else(|| panic!("no separation line in:\n{}", out.stdout));
    let acc: f64 = line.rsplit("balanced accuracy ").next().unwrap()[..5]
        .parse()
        .unwrap();
    // Measured 1.000 (ore at most 0.12, piles at least 0.51, L = 50 px).
    assert!(acc >= 0.9, "{line}");
    assert!(
        out.stdout.contains("edge_short_ratio of true piles: n 3"),
        "{}",
        out.stdout
    );
}

/// `--outline-visibility` measures the image against the truth: a finer hr
/// shows more of the true outline as a colour step, the edge share does not
/// depend on hr, and the truth scored as labels finds its whole outline
/// (boundary recall 1) while the image shows only part of it.
#[test]
fn outline_visibility_grows_as_hr_shrinks() {
    let rec = sim_recording();
    let tmp = tempfile::tempdir().unwrap();
    let (_, lab) = predict_from_truth(tmp.path(), |_| true);
    let text = std::fs::read_to_string(root().join("config/oresight.toml")).unwrap();
    let run = |hr: &str| -> (serde_json::Value, String) {
        let dir = tmp.path().join(format!("hr{hr}"));
        std::fs::create_dir_all(&dir).unwrap();
        let cfg = dir.join("oresight.toml");
        let calibration = root().join("config/calibration.toml");
        let t: String = text
            .lines()
            .map(|l| match l {
                l if l.starts_with("hr = ") => format!("hr = {hr}\n"),
                "calibration = \"calibration.toml\"" => {
                    format!("calibration = {:?}\n", calibration.to_str().unwrap())
                }
                l => format!("{l}\n"),
            })
            .collect();
        assert!(
            t.contains(&format!("\nhr = {hr}\n")),
            "no hr key in the config"
        );
        std::fs::write(&cfg, t).unwrap();
        let pictures = dir.join("vis");
        let (v, out) = evaluate_json(
            &[
                "--recording",
                rec.to_str().unwrap(),
                "--labels",
                lab.to_str().unwrap(),
                "--outline-visibility",
                "--visibility-out",
                pictures.to_str().unwrap(),
                "--config",
                cfg.to_str().unwrap(),
            ],
            &dir.join("report.json"),
        );
        (v, out.stdout)
    };
    let (paper, stdout) = run("6.5");
    let (fine, _) = run("2");
    assert!(
        stdout.contains("outline shown  colour step >= hr 6.5 on"),
        "{stdout}"
    );
    let share =
        |v: &serde_json::Value, k: &str| v["outline_visibility"][k]["all"].as_f64().unwrap();
    // Measured 0.606 at hr 6.5 (ore 0.683, piles 0.452), edges 0.711.
    let (c_paper, c_fine) = (share(&paper, "colour_step"), share(&fine, "colour_step"));
    assert!(
        (0.2..0.95).contains(&c_paper),
        "colour step share {c_paper} at hr 6.5"
    );
    assert!(
        c_fine > c_paper + 0.1,
        "hr 2 shows {c_fine}, hr 6.5 {c_paper}"
    );
    assert_eq!(share(&fine, "edge"), share(&paper, "edge"));
    assert!(
        (0.3..1.0).contains(&share(&paper, "edge")),
        "{}",
        share(&paper, "edge")
    );
    let recall = paper["overall"]["mean_boundary_recall"].as_f64().unwrap();
    assert!((recall - 1.0).abs() < 1e-9, "truth's own recall {recall}");
    assert_eq!(paper["outline_visibility"]["hr"].as_f64(), Some(6.5));
    // The truth as labels finds its whole outline: the picture is half size
    // and every outline pixel in it is green, none yellow or red.
    let pic = image::open(tmp.path().join("hr6.5/vis/000000.png"))
        .unwrap()
        .to_rgb8();
    assert_eq!(pic.dimensions(), (1024, 768));
    let count = |c: [u8; 3]| pic.pixels().filter(|p| p.0 == c).count();
    assert!(count([0, 230, 0]) > 1000, "{} green", count([0, 230, 0]));
    assert_eq!((count([255, 210, 0]), count([255, 0, 60])), (0, 0));
}

/// Every scene scorer against a prediction whose errors are known, each
/// figure worked out by hand: the truth with every ore rock 2 cm too high,
/// its volume 25% too large, its centroid 3 cm off along the floor and 4 cm
/// along the normal (5 cm in all), every fourth row of its outline lost to
/// the floor, one ore rock called a pile, and each frame's floor 1 degree
/// and 1 cm off.
#[test]
fn known_errors_score_their_hand_computed_figures() {
    use nalgebra::{Unit, UnitQuaternion, Vector3};
    let tmp = tempfile::tempdir().unwrap();
    let (res, lab) = predict_from_truth(tmp.path(), |_| true);
    let layout = Layout::new(sim_recording());
    let (mut ore_n, mut pile_n) = (0u32, 0u32);
    let (mut iou_sum, mut flipped) = (0.0, false);
    let mut lines = String::new();
    for line in std::fs::read_to_string(&res).unwrap().lines() {
        let mut r: FrameResult = serde_json::from_str(line).unwrap();
        let truth = recording::read_truth(&layout, r.frame).unwrap();
        let tf = truth.floor.clone().unwrap();
        let n = Vector3::from(tf.normal);
        let along = n.cross(&Vector3::x()).normalize();
        let label_path = lab.join(format!("{:06}.png", r.frame));
        let mut img = recording::read_label_png(&label_path).unwrap();
        let size = |id: u32| img.pixels().filter(|p| p.0[0] as u32 == id).count() as f64;
        for g in &mut r.regions {
            let inst = truth.instances.iter().find(|i| i.id == g.id).unwrap();
            let n_px = size(g.id);
            if n_px < 500.0 {
                continue; // not scored
            }
            if inst.class == "pile" {
                pile_n += 1;
                continue;
            }
            ore_n += 1;
            g.height_m += 0.02;
            g.volume_m3 *= 1.25;
            let c = Vector3::from(g.centroid_m) + along * 0.03 + n * 0.04;
            g.centroid_m = [c.x, c.y, c.z];
            let kept = img
                .enumerate_pixels()
                .filter(|(_, y, p)| p.0[0] as u32 == g.id && y % 4 != 0)
                .count() as f64;
            iou_sum += kept / n_px;
            if !flipped {
                g.class = RockClass::Pile;
                flipped = true;
            }
        }
        let ore: Vec<u32> = truth
            .instances
            .iter()
            .filter(|i| i.class == "ore")
            .map(|i| i.id)
            .collect();
        for (_, y, p) in img.enumerate_pixels_mut() {
            if y % 4 == 0 && ore.contains(&(p.0[0] as u32)) {
                p.0[0] = 0;
            }
        }
        img.save(&label_path).unwrap();
        let tilt = UnitQuaternion::from_axis_angle(&Unit::new_normalize(along), 1f64.to_radians());
        let tilted = tilt * n;
        r.floor = Some(FloorResult {
            normal: [tilted.x, tilted.y, tilted.z],
            d_m: tf.d_m + 0.01,
            rms_m: 0.0,
        });
        lines.push_str(&serde_json::to_string(&r).unwrap());
        lines.push('\n');
    }
    std::fs::write(&res, lines).unwrap();
    let (report, _) = score(tmp.path(), &res, &lab);
    let o = &report["overall"];
    let f = |k: &str| o[k].as_f64().unwrap_or_else(|| panic!("{k} in {o}"));
    assert!(ore_n >= 10 && pile_n >= 2, "{ore_n} ore, {pile_n} piles");
    let (no, np) = (ore_n as f64, pile_n as f64);
    for (k, want) in [
        ("ore_height_mae_m", 0.02),
        ("ore_volume_mean_rel_err", 0.25),
        ("ore_centroid_mean_err_m", 0.05),
        ("ore_centroid_floor_mean_err_m", 0.03),
        ("floor_mean_angle_deg", 1.0),
        ("floor_mean_dist_m", 0.01),
        ("mean_iou_matched_ore", iou_sum / no),
        // One ore rock called a pile: ore TP N-1 of N, pile TP M of M+1.
        ("ore_f1", 2.0 * (no - 1.0) / (2.0 * no - 1.0)),
        ("pile_f1", 2.0 * np / (2.0 * np + 1.0)),
        ("class_accuracy", (no + np - 1.0) / (no + np)),
    ] {
        assert!((f(k) - want).abs() < 1e-6, "{k} = {}, by hand {want}", f(k));
    }
    assert_eq!(o["matched"].as_u64(), Some((ore_n + pile_n) as u64));
}
