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

/// Fast mode is no worse than exact mode on a full simulated winze frame,
/// judged against the truth: ARI and boundary recall of the rock outlines.
/// The two modes' partitions also agree with each other above a bound.
#[test]
fn fast_mode_is_no_worse_than_exact_mode_on_a_sim_frame() {
    use oresight::evaluate::partition::{adjusted_rand_index, Contingency};
    use oresight::evaluate::scene::boundary_recall;
    use oresight::segment::{mean_shift, MeanShiftParams, Mode};
    let src = oresight::source::ReplaySource::open(&sim_recording(), false, false).unwrap();
    let e = oresight::recording::read_frames_csv(src.layout()).unwrap()[0];
    let frame = src.read(&e).unwrap().rgb.image;
    let truth: Vec<u16> = oresight::recording::read_label_png(&src.layout().truth_labels(0))
        .unwrap()
        .into_raw();
    let run = |mode| {
        mean_shift(
            &frame,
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
    let vs_truth = |l: &[u32]| {
        let ari = adjusted_rand_index(&Contingency::from_labels(
            truth.iter().map(|&t| t as u32),
            l.iter().copied(),
        ));
        let l16: Vec<u16> = l.iter().map(|&v| v as u16).collect();
        let recall = boundary_recall(frame.width() as usize, &truth, &l16, 3).unwrap();
        (ari, recall)
    };
    let ((ari_x, rec_x), (ari_f, rec_f)) = (vs_truth(&exact), vs_truth(&fast));
    let between = adjusted_rand_index(&Contingency::from_labels(
        exact.iter().copied(),
        fast.iter().copied(),
    ));
    eprintln!(
        "vs truth: exact ARI {ari_x:.3} recall {rec_x:.3}; fast ARI {ari_f:.3} recall {rec_f:.3}; fast vs exact ARI {between:.3}"
    );
    // Measured: exact 0.358 / 0.370, fast 0.757 / 0.522 (fast keeps a pale rock
    // that exact merges into the floor).
    assert!(
        ari_f >= ari_x - 0.05,
        "fast ARI {ari_f:.3} vs exact {ari_x:.3}"
    );
    assert!(
        rec_f >= rec_x - 0.05,
        "fast recall {rec_f:.3} vs exact {rec_x:.3}"
    );
    // Measured 0.49: large floor regions split differently; a fast mode
    // that lost the method (one region, or noise) falls far below.
    assert!(between > 0.35, "fast vs exact ARI {between:.3}");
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
