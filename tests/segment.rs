//! `oresight segment` on image files.

mod common;

use common::*;

#[test]
fn segment_writes_labels_and_overlay_and_refuses_16_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let img = image::RgbImage::from_fn(120, 80, |x, _| {
        if x < 60 {
            image::Rgb([90, 80, 70])
        } else {
            image::Rgb([200, 190, 170])
        }
    });
    let input = tmp.path().join("in.png");
    img.save(&input).unwrap();
    let (labels, overlay) = (tmp.path().join("l.png"), tmp.path().join("o.png"));
    let out = oresight(&[
        "segment",
        input.to_str().unwrap(),
        "--labels-out",
        labels.to_str().unwrap(),
        "--overlay-out",
        overlay.to_str().unwrap(),
        "--mode",
        "exact",
    ]);
    assert!(out.ok, "{}", out.stderr);
    assert!(out.stderr.contains("2 regions"), "{}", out.stderr);
    let l = oresight::recording::read_label_png(&labels).unwrap();
    assert_ne!(l.get_pixel(10, 10), l.get_pixel(110, 10));
    assert_eq!(
        image::open(&overlay).unwrap().to_rgb8().get_pixel(59, 40).0,
        [255, 40, 40],
        "boundary drawn"
    );

    let deep = tmp.path().join("deep.png");
    image::ImageBuffer::<image::Rgb<u16>, Vec<u16>>::new(16, 16)
        .save(&deep)
        .unwrap();
    let out = oresight(&[
        "segment",
        deep.to_str().unwrap(),
        "--labels-out",
        labels.to_str().unwrap(),
    ]);
    assert!(!out.ok);
    assert!(
        out.stderr.contains("deep.png") && out.stderr.contains("8-bit"),
        "{}",
        out.stderr
    );

    let out = oresight(&["segment", input.to_str().unwrap(), "--hs", "-1"]);
    assert!(!out.ok);
    assert!(out.stderr.contains("hs = -1"), "{}", out.stderr);

    let broken = tmp.path().join("broken.png");
    std::fs::write(&broken, b"\x89PNG not really").unwrap();
    let out = oresight(&["segment", broken.to_str().unwrap()]);
    assert!(!out.ok);
    assert!(out.stderr.contains("broken.png"), "{}", out.stderr);
}

/// Fast mode agrees with exact mode on a simulated winze frame, and neither
/// merges the rocks into the floor.
#[test]
fn fast_mode_agrees_with_exact_mode_on_a_sim_frame() {
    use oresight::evaluate::partition::{adjusted_rand_index, Contingency};
    use oresight::segment::{mean_shift, MeanShiftParams, Mode};
    let src = oresight::source::ReplaySource::open(&sim_recording(), false, false).unwrap();
    let e = oresight::recording::read_frames_csv(src.layout()).unwrap()[0];
    let frame = src.read(&e).unwrap().rgb.image;
    let (x0, y0, w, h) = (700u32, 400u32, 640u32, 480u32);
    let img = image::imageops::crop_imm(&frame, x0, y0, w, h).to_image();
    let run = |mode| {
        mean_shift(
            &img,
            &MeanShiftParams {
                hs: 7.0,
                hr: 6.5,
                min_region: 50,
                mode,
            },
        )
        .unwrap()
        .segmentation
        .labels
    };
    let (exact, fast) = (run(Mode::Exact), run(Mode::Fast));
    let ari = adjusted_rand_index(&Contingency::from_labels(
        exact.iter().copied(),
        fast.iter().copied(),
    ));
    eprintln!("fast vs exact ARI {ari:.3}");
    // Measured 0.59: the modes differ inside textured floor and on the pile,
    // which splits texture differently; the rock/floor separation below is
    // what matters, and what a broken fast mode loses first.
    assert!(ari > 0.5, "fast vs exact ARI {ari:.3}");
    // The crop holds a true rock: its pixels must not share one region with most of the floor.
    let truth = oresight::recording::read_label_png(&src.layout().truth_labels(0)).unwrap();
    let crop_truth: Vec<u16> = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| truth.get_pixel(x0 + x, y0 + y).0[0])
        .collect();
    assert!(crop_truth.iter().any(|&t| t > 0), "the crop shows a rock");
    let c = Contingency::from_labels(crop_truth.iter().map(|&t| t as u32), fast.iter().copied());
    let floor_region = c
        .joint
        .iter()
        .filter(|((t, _), _)| *t == 0)
        .max_by_key(|(_, &n)| n)
        .map(|((_, p), _)| *p)
        .unwrap();
    let rock_px: u64 = c
        .truth
        .iter()
        .filter(|(t, _)| **t > 0)
        .map(|(_, n)| n)
        .sum();
    let rock_in_floor: u64 = c
        .joint
        .iter()
        .filter(|((t, p), _)| *t > 0 && *p == floor_region)
        .map(|(_, n)| n)
        .sum();
    assert!(
        (rock_in_floor as f64) < 0.2 * rock_px as f64,
        "{rock_in_floor} of {rock_px} rock pixels fell into the floor's region"
    );
}

#[test]
fn segment_a_recording_and_score_its_labels_alone() {
    let tmp = tempfile::tempdir().unwrap();
    let labels = tmp.path().join("lab");
    let rec = sim_recording();
    let out = oresight(&[
        "segment",
        rec.to_str().unwrap(),
        "--mode",
        "fast",
        "--labels-out",
        labels.to_str().unwrap(),
    ]);
    assert!(out.ok, "{}", out.stderr);
    assert_eq!(
        std::fs::read_dir(&labels).unwrap().count(),
        3,
        "one label image per frame"
    );
    let json = tmp.path().join("report.json");
    let out = oresight(&[
        "evaluate",
        "--recording",
        rec.to_str().unwrap(),
        "--labels",
        labels.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(out.ok, "{}", out.stderr);
    assert!(out.stdout.contains("labels only"), "{}", out.stdout);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
    let o = &report["overall"];
    assert!(
        report["missing_results"].as_array().unwrap().is_empty(),
        "labels alone are scored, not counted missing"
    );
    // Mean-shift finds every rock as at least one region of its own.
    assert!(
        o["mean_largest_region_cover"].as_f64().unwrap() > 0.7,
        "{o}"
    );
    assert!(o["mean_regions_per_rock"].as_f64().unwrap() >= 1.0, "{o}");
}
