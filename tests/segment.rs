//! `oresight segment` on image files.

mod common;

use common::*;
use std::collections::HashMap;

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

    // The merged stage (the default) also writes the edge map.
    let edges = tmp.path().join("e.png");
    let out = oresight(&[
        "segment",
        input.to_str().unwrap(),
        "--labels-out",
        labels.to_str().unwrap(),
        "--edges-out",
        edges.to_str().unwrap(),
    ]);
    assert!(out.ok, "{}", out.stderr);
    assert!(out.stderr.contains("2 regions"), "{}", out.stderr);
    let e = image::open(&edges).unwrap().to_luma8();
    assert_eq!(e.dimensions(), (120, 80));
    let lit: Vec<u32> = e
        .enumerate_pixels()
        .filter(|p| p.2 .0[0] > 0)
        .map(|p| p.0)
        .collect();
    assert!(lit.len() > 40, "the step is an edge: {} px", lit.len());
    assert!(
        lit.iter().all(|&x| (56..=63).contains(&x)),
        "edges only at the step: {lit:?}"
    );
    let out = oresight(&[
        "segment",
        input.to_str().unwrap(),
        "--stage",
        "meanshift",
        "--edges-out",
        edges.to_str().unwrap(),
    ]);
    assert!(
        !out.ok && out.stderr.contains("--stage merged"),
        "{}",
        out.stderr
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
    assert!(out.stderr.contains("`segment.hs` = -1"), "{}", out.stderr);

    let broken = tmp.path().join("broken.png");
    std::fs::write(&broken, b"\x89PNG not really").unwrap();
    let out = oresight(&["segment", broken.to_str().unwrap()]);
    assert!(!out.ok);
    assert!(out.stderr.contains("broken.png"), "{}", out.stderr);
}

/// Frame 0 of the committed recording and its true instance labels.
fn sim_frame_0() -> (image::RgbImage, Vec<u16>) {
    let src = oresight::source::ReplaySource::open(&sim_recording(), false, false).unwrap();
    let e = oresight::recording::read_frames_csv(src.layout()).unwrap()[0];
    let frame = src.read(&e).unwrap().rgb.image;
    let truth = oresight::recording::read_label_png(&src.layout().truth_labels(0))
        .unwrap()
        .into_raw();
    (frame, truth)
}

/// ARI against the truth and boundary recall (3 px) of the rock outlines.
fn against_truth(width: u32, truth: &[u16], labels: &[u32]) -> (f64, f64) {
    use oresight::evaluate::partition::{adjusted_rand_index, Contingency};
    let ari = adjusted_rand_index(&Contingency::from_labels(
        truth.iter().map(|&t| t as u32),
        labels.iter().copied(),
    ));
    let l16: Vec<u16> = labels.iter().map(|&v| v as u16).collect();
    let recall =
        oresight::evaluate::scene::boundary_recall(width as usize, truth, &l16, 3).unwrap();
    (ari, recall)
}

/// Fast mode is no worse than exact mode on a full simulated winze frame,
/// judged against the truth: ARI and boundary recall of the rock outlines.
/// The two modes' partitions also agree with each other above a bound.
#[test]
fn fast_mode_is_no_worse_than_exact_mode_on_a_sim_frame() {
    use oresight::evaluate::partition::{adjusted_rand_index, Contingency};
    use oresight::segment::{mean_shift, MeanShiftParams, Mode};
    let (frame, truth) = sim_frame_0();
    let run = |mode| {
        mean_shift(
            &frame,
            &MeanShiftParams {
                hs: 7.0,
                hr: 6.5,
                min_region: 50,
                mode,
                hr_per_noise: 0.0,
            },
        )
        .unwrap()
        .segmentation
        .labels
    };
    let (exact, fast) = (run(Mode::Exact), run(Mode::Fast));
    let vs_truth = |l: &[u32]| against_truth(frame.width(), &truth, l);
    let ((ari_x, rec_x), (ari_f, rec_f)) = (vs_truth(&exact), vs_truth(&fast));
    let between = adjusted_rand_index(&Contingency::from_labels(
        exact.iter().copied(),
        fast.iter().copied(),
    ));
    eprintln!(
        "vs truth: exact ARI {ari_x:.3} recall {rec_x:.3}; fast ARI {ari_f:.3} recall {rec_f:.3}; fast vs exact ARI {between:.3}"
    );
    // Measured: exact 0.342 / 0.394, fast 0.722 / 0.504 (fast keeps a pale rock
    // that exact merges into the floor).
    assert!(
        ari_f >= ari_x - 0.05,
        "fast ARI {ari_f:.3} vs exact {ari_x:.3}"
    );
    assert!(
        rec_f >= rec_x - 0.05,
        "fast recall {rec_f:.3} vs exact {rec_x:.3}"
    );
    // Against the truth, not only relative to exact mode.
    assert!(ari_f >= 0.65, "fast ARI against the truth {ari_f:.3}");
    assert!(rec_f >= 0.45, "fast recall against the truth {rec_f:.3}");
    // Measured 0.45: large floor regions split differently; a fast mode
    // that lost the method (one region, or noise) falls far below.
    assert!(between > 0.35, "fast vs exact ARI {between:.3}");
}

/// At the config's default bandwidths (hr 1.25, finer than the paper's
/// 6.5, because ore looks like the floor) mean-shift over-segments as the
/// method expects and finds the rock outlines: boundary recall of at least
/// 0.9 in fast mode, no worse than exact mode, and after edge merging the
/// fast partition is no worse than the exact one (ARI against the truth).
#[test]
fn at_the_default_bandwidths_fast_mode_finds_the_rock_outlines() {
    use oresight::segment::{mean_shift, merge_by_edges, MeanShiftParams, Mode};
    let (frame, truth) = sim_frame_0();
    let d = oresight::config::SegmentConfig::default();
    let mp = oresight::config::EdgeConfig::default().merge_params();
    let score = |l: &[u32]| against_truth(frame.width(), &truth, l);
    let run = |mode| {
        let p = MeanShiftParams {
            hs: d.hs,
            hr: d.hr,
            min_region: d.min_region,
            mode,
            hr_per_noise: 0.0,
        };
        let seg = mean_shift(&frame, &p).unwrap();
        let alone = score(&seg.segmentation.labels);
        let merged = merge_by_edges(&frame, seg, &mp);
        (alone, score(&merged.segmented.segmentation.labels))
    };
    let ((_, rec_x), (ari_xm, _)) = run(Mode::Exact);
    let ((_, rec_f), (ari_fm, _)) = run(Mode::Fast);
    eprintln!(
        "hr {}: recall exact {rec_x:.3} fast {rec_f:.3}; ARI after merging exact {ari_xm:.3} fast {ari_fm:.3}",
        d.hr
    );
    // Measured: recall exact 0.847, fast 0.965; ARI after merging exact
    // 0.261, fast 0.859 (at hr 6.5 fast recall is 0.52: see the test above).
    assert!(rec_f >= 0.9, "fast recall {rec_f:.3}");
    assert!(
        rec_f >= rec_x - 0.02,
        "fast recall {rec_f:.3} vs exact {rec_x:.3}"
    );
    assert!(
        ari_fm >= ari_xm - 0.02,
        "merged ARI fast {ari_fm:.3} vs exact {ari_xm:.3}"
    );
    assert!(
        ari_fm >= 0.75,
        "merged fast ARI against the truth {ari_fm:.3}"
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
        "--overlay-out",
        tmp.path().join("ov").to_str().unwrap(),
        "--edges-out",
        tmp.path().join("edges").to_str().unwrap(),
    ]);
    assert!(out.ok, "{}", out.stderr);
    for dir in ["lab", "ov", "edges"] {
        assert_eq!(
            std::fs::read_dir(tmp.path().join(dir)).unwrap().count(),
            3,
            "one {dir} image per frame"
        );
    }
    let (report, out) = evaluate_json(
        &[
            "--recording",
            rec.to_str().unwrap(),
            "--labels",
            labels.to_str().unwrap(),
        ],
        &tmp.path().join("report.json"),
    );
    assert!(out.stdout.contains("labels only"), "{}", out.stdout);
    let o = &report["overall"];
    assert!(
        report["missing_results"].as_array().unwrap().is_empty(),
        "labels alone are scored, not counted missing"
    );
    assert!(
        o["mean_largest_region_cover"].as_f64().unwrap() > 0.7,
        "{o}"
    );
    // How many true rocks (500 px or more, as the scorer counts them) are
    // found as regions of their own: one that lies at least 90% inside the
    // rock and covers at least a third of it. Counted here from the label
    // images. Measured: 12 of 18. Colour alone joins four pale rocks to the
    // floor region (frame 1 rocks 1 and 3, frame 2 rocks 1 and 4) and two
    // touching rocks to a neighbour (frame 0 rocks 1 and 6, half of their
    // regions outside them); the height map finds those
    // (tests/replay.rs, replay_finds_the_true_rocks).
    let layout = oresight::recording::Layout::new(&rec);
    let (mut found, mut rocks, mut missed) = (0, 0, Vec::new());
    for i in 0..3u64 {
        let truth = oresight::recording::read_label_png(&layout.truth_labels(i)).unwrap();
        let ours =
            oresight::recording::read_label_png(&labels.join(format!("{i:06}.png"))).unwrap();
        let mut joint: HashMap<(u16, u16), u64> = HashMap::new();
        let (mut size_t, mut size_p) = (HashMap::<u16, u64>::new(), HashMap::<u16, u64>::new());
        for (t, p) in truth.pixels().zip(ours.pixels()) {
            *joint.entry((t.0[0], p.0[0])).or_default() += 1;
            *size_t.entry(t.0[0]).or_default() += 1;
            *size_p.entry(p.0[0]).or_default() += 1;
        }
        for (&t, &n) in size_t.iter().filter(|(&t, &n)| t > 0 && n >= 500) {
            let own = joint
                .iter()
                .filter(|(&(tt, p), &j)| tt == t && j * 10 >= size_p[&p] * 9)
                .map(|(_, &j)| j)
                .max()
                .unwrap_or(0);
            rocks += 1;
            if own * 3 >= n {
                found += 1;
            } else {
                missed.push((i, t, own as f64 / n as f64));
            }
        }
    }
    eprintln!("{found} of {rocks} rocks have a region of their own; missed {missed:?}");
    assert!(rocks >= 15, "{rocks} rocks scored");
    assert!(
        found >= 11,
        "{found} of {rocks}; missed (frame, rock, cover): {missed:?}"
    );
}

/// Edge-supported merging on a simulated frame: fewer regions, still a
/// partition into connected regions, with a consistent region map.
#[test]
fn merging_keeps_a_partition_of_connected_regions() {
    use oresight::segment::{segment_merged, MeanShiftParams, MergeParams, Mode};
    let src = oresight::source::ReplaySource::open(&sim_recording(), false, false).unwrap();
    let e = oresight::recording::read_frames_csv(src.layout()).unwrap()[0];
    let frame = src.read(&e).unwrap().rgb.image;
    let p = MeanShiftParams {
        hs: 7.0,
        hr: 6.5,
        min_region: 50,
        mode: Mode::Fast,
        hr_per_noise: 0.0,
    };
    let m = segment_merged(&frame, &p, &MergeParams::default()).unwrap();
    let seg = &m.segmented.segmentation;
    assert!(
        seg.regions < m.regions_before,
        "{} -> {}",
        m.regions_before,
        seg.regions
    );
    assert!(m.edges().edge_pixels() > 1000, "edges found");
    let (w, h) = (seg.width as usize, seg.height as usize);
    // Every label 1..=n appears, and each is one 8-connected component.
    let n = seg.regions as usize;
    let mut seen = vec![false; n + 1];
    let mut components = vec![0u32; n + 1];
    let mut visited = vec![false; w * h];
    for start in 0..w * h {
        if visited[start] {
            continue;
        }
        let l = seg.labels[start] as usize;
        assert!((1..=n).contains(&l), "label {l} out of 1..={n}");
        seen[l] = true;
        components[l] += 1;
        visited[start] = true;
        let mut stack = vec![start];
        while let Some(i) = stack.pop() {
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (u, v) = (x + dx, y + dy);
                    if u < 0 || v < 0 || u >= w as i64 || v >= h as i64 {
                        continue;
                    }
                    let j = v as usize * w + u as usize;
                    if !visited[j] && seg.labels[j] as usize == l {
                        visited[j] = true;
                        stack.push(j);
                    }
                }
            }
        }
    }
    assert!(seen[1..].iter().all(|&s| s), "every label is used");
    assert!(
        components[1..].iter().all(|&c| c == 1),
        "regions are connected"
    );
    let area: u64 = m.segmented.map.stats.iter().map(|s| s.area).sum();
    assert_eq!(area, (w * h) as u64, "region areas cover the image");
    assert_eq!(m.edge_lengths.len(), n);
}

/// `--t-c` moves merging along its trade-off, as the figures say: a
/// higher t_c merges more (fewer regions per rock, larger cover) and loses
/// more of the rock outlines. Out-of-range values and `--t-c` without
/// merging are refused by name.
#[test]
fn t_c_trades_rock_outlines_for_fewer_regions() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = sim_recording();
    let score = |t_c: &str| {
        let labels = tmp.path().join(format!("lab-{t_c}"));
        let out = oresight(&[
            "segment",
            rec.to_str().unwrap(),
            "--t-c",
            t_c,
            "--labels-out",
            labels.to_str().unwrap(),
        ]);
        assert!(out.ok, "{}", out.stderr);
        let (report, _) = evaluate_json(
            &[
                "--recording",
                rec.to_str().unwrap(),
                "--labels",
                labels.to_str().unwrap(),
            ],
            &tmp.path().join(format!("report-{t_c}.json")),
        );
        let o = &report["overall"];
        let f = |k: &str| o[k].as_f64().unwrap_or_else(|| panic!("{k} in {o}"));
        (
            f("mean_regions_per_rock"),
            f("mean_largest_region_cover"),
            f("mean_boundary_recall"),
        )
    };
    let (low, high) = (score("0"), score("0.9"));
    eprintln!("t_c 0: {low:?}; t_c 0.9: {high:?} (regions per rock, cover, recall)");
    assert!(high.0 < low.0, "regions per rock {high:?} vs {low:?}");
    assert!(high.1 > low.1, "cover {high:?} vs {low:?}");
    assert!(high.2 < low.2, "recall {high:?} vs {low:?}");

    let frame = rec.join("rgb/000000.png");
    let out = oresight(&["segment", frame.to_str().unwrap(), "--t-c", "1.5"]);
    assert!(
        !out.ok && out.stderr.contains("t_c = 1.5") && out.stderr.contains("between 0 and 1"),
        "{}",
        out.stderr
    );
    let out = oresight(&[
        "segment",
        frame.to_str().unwrap(),
        "--t-c",
        "0.5",
        "--stage",
        "meanshift",
    ]);
    assert!(
        !out.ok && out.stderr.contains("--t-c needs --stage merged"),
        "{}",
        out.stderr
    );
}
