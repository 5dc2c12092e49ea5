//! Replay of recordings through the whole pipeline, via the real binary.

mod common;

use common::*;
use oresight::recording::{self, Layout};
use std::collections::{BTreeSet, HashMap};

const REGION_FIELDS: &[&str] = &[
    "id",
    "class",
    "area_px",
    "bbox_px",
    "centroid_px",
    "points",
    "height_m",
    "centroid_m",
    "size_m",
    "volume_m3",
    "crack_point_m",
    "edge_short_ratio",
    "confidence",
];

#[test]
fn sim_frames_replay_end_to_end() {
    let rec = sim_recording();
    let run = replay_to_temp(&rec);
    let (out, res, lab) = (&run.out, run.results(), run.labels());
    assert!(out.ok, "{}", out.stderr);
    assert!(
        out.stderr.contains("frames 3 published"),
        "summary: {}",
        out.stderr
    );

    let layout = Layout::new(&rec);
    let entries = recording::read_frames_csv(&layout).unwrap();
    let results = results(&res);
    assert_eq!(results.len(), entries.len(), "one result per frame pair");
    for (r, e) in results.iter().zip(&entries) {
        assert_eq!(r["schema"], "ore-result/1");
        assert_eq!(r["frame"].as_u64(), Some(e.index));
        assert_eq!(r["rgb_ts_ns"].as_u64(), Some(e.rgb_ts_ns));
        assert_eq!(r["tof_ts_ns"].as_u64(), Some(e.tof_ts_ns));
        assert!(r["latency_ms"].as_f64().unwrap() > 0.0);
        let floor = &r["floor"];
        let n: Vec<f64> = floor["normal"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert!((n.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-6);
        assert!(floor["d_m"].as_f64().unwrap() > 0.0 && floor["rms_m"].as_f64().is_some());

        // The label image holds exactly the listed ids, with their areas.
        let labels = recording::read_label_png(&lab.join(format!("{:06}.png", e.index))).unwrap();
        assert_eq!(labels.dimensions(), (2048, 1536));
        let mut area: HashMap<u32, u64> = HashMap::new();
        for p in labels.pixels().filter(|p| p.0[0] > 0) {
            *area.entry(p.0[0] as u32).or_default() += 1;
        }
        let regions = r["regions"].as_array().unwrap();
        assert!(!regions.is_empty(), "the sim frames have rocks");
        let listed: BTreeSet<u32> = regions
            .iter()
            .map(|g| g["id"].as_u64().unwrap() as u32)
            .collect();
        assert_eq!(listed, area.keys().copied().collect::<BTreeSet<_>>());
        for g in regions {
            for f in REGION_FIELDS {
                assert!(g.get(*f).is_some(), "region field {f} missing: {g}");
            }
            assert_eq!(
                g["area_px"].as_u64(),
                Some(area[&(g["id"].as_u64().unwrap() as u32)])
            );
            assert!(["ore", "pile"].contains(&g["class"].as_str().unwrap()));
            let c = g["confidence"].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&c));
        }
    }
}

/// Whether a pixel of instance `id` has another instance within `r` px
/// along a row or column.
fn touches_another(
    truth: &image::ImageBuffer<image::Luma<u16>, Vec<u16>>,
    id: u16,
    r: i64,
) -> bool {
    let (w, h) = (truth.width() as i64, truth.height() as i64);
    truth.enumerate_pixels().any(|(x, y, p)| {
        p.0[0] == id
            && (-r..=r).any(|d| {
                [(x as i64 + d, y as i64), (x as i64, y as i64 + d)]
                    .iter()
                    .any(|&(u, v)| {
                        (0..w).contains(&u) && (0..h).contains(&v) && {
                            let o = truth.get_pixel(u as u32, v as u32).0[0];
                            o != 0 && o != id
                        }
                    })
            })
    })
}

/// The default method must find the rocks the simulator put there: every
/// true instance taller than 15 cm that stands alone (no other instance
/// within 3 px) has at least 80% of it covered by one listed region.
/// (Where mean-shift joins a faint rock to the floor, its outline comes from
/// 6 px cells of the height map: blocky, but down to its flanks.)
#[test]
fn replay_finds_the_true_rocks() {
    let rec = sim_recording();
    let run = replay_to_temp(&rec);
    let (out, res, lab) = (&run.out, run.results(), run.labels());
    assert!(out.ok, "{}", out.stderr);
    let layout = Layout::new(&rec);
    let results = results(&res);
    let mut checked = 0;
    for r in &results {
        let idx = r["frame"].as_u64().unwrap();
        let truth = recording::read_label_png(&layout.truth_labels(idx)).unwrap();
        let ours = recording::read_label_png(&lab.join(format!("{idx:06}.png"))).unwrap();
        for inst in recording::read_truth(&layout, idx)
            .unwrap()
            .instances
            .iter()
            .filter(|i| i.height_m > 0.15)
            .filter(|i| !touches_another(&truth, i.id as u16, 3))
        {
            let mut overlap: HashMap<u16, u64> = HashMap::new();
            let mut size = 0u64;
            for (t, o) in truth.pixels().zip(ours.pixels()) {
                if t.0[0] as u32 == inst.id {
                    size += 1;
                    *overlap.entry(o.0[0]).or_default() += 1;
                }
            }
            let best = overlap
                .iter()
                .filter(|(k, _)| **k > 0)
                .map(|(_, v)| *v)
                .max()
                .unwrap_or(0);
            assert!(
                best * 5 > size * 4,
                "frame {idx}: instance {} ({}) is covered {best} of {size} px",
                inst.id,
                inst.class
            );
            checked += 1;
        }
    }
    assert!(checked >= 6, "enough rocks were checked: {checked}");
}

#[test]
fn corrupt_and_wrong_size_frames_are_skipped_and_named() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = tmp.path().join("rec");
    copy_dir(&sim_recording(), &rec);
    // Frame 0: a truncated RGB PNG. Frame 1: a ToF frame of the wrong size.
    let rgb0 = rec.join("rgb/000000.png");
    let bytes = std::fs::read(&rgb0).unwrap();
    std::fs::write(&rgb0, &bytes[..bytes.len() / 3]).unwrap();
    let small = image::ImageBuffer::<image::Rgba<u16>, Vec<u16>>::new(320, 240);
    small.save(rec.join("tof/000001.png")).unwrap();
    let res = tmp.path().join("r.jsonl");
    let out = oresight(&[
        "replay",
        rec.to_str().unwrap(),
        "--results-out",
        res.to_str().unwrap(),
    ]);
    assert!(out.ok, "a bad frame must not stop the run: {}", out.stderr);
    assert!(
        out.stderr.contains("000000.png"),
        "the corrupt file is named: {}",
        out.stderr
    );
    assert!(
        out.stderr.contains("tof/000001.png") && out.stderr.contains("320x240"),
        "the wrong-size file is named: {}",
        out.stderr
    );
    assert!(out.stderr.contains("2 skipped"), "{}", out.stderr);
    let results = results(&res);
    assert_eq!(results.len(), 1);
    assert_eq!(results[0]["frame"], 2, "the good frame is still processed");
}

#[test]
fn missing_frame_file_is_skipped() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = tmp.path().join("rec");
    copy_dir(&sim_recording(), &rec);
    std::fs::remove_file(rec.join("tof/000002.png")).unwrap();
    let res = tmp.path().join("r.jsonl");
    let out = oresight(&[
        "replay",
        rec.to_str().unwrap(),
        "--results-out",
        res.to_str().unwrap(),
    ]);
    assert!(out.ok, "{}", out.stderr);
    assert!(out.stderr.contains("tof/000002.png"), "{}", out.stderr);
    assert_eq!(results(&res).len(), 2);
}

#[test]
fn rgb8_recording_replays_like_bayer() {
    // Re-store the committed BayerRG8 recording as RGB8 and replay both.
    let tmp = tempfile::tempdir().unwrap();
    let src = oresight::source::ReplaySource::open(&sim_recording(), false, false).unwrap();
    let mut meta = src.meta().clone();
    meta.rgb.pixel_format = recording::RgbPixelFormat::RGB8;
    let rec = tmp.path().join("rgb8");
    let mut w = oresight::record::RecordingWriter::create(&rec, meta).unwrap();
    let entries = recording::read_frames_csv(src.layout()).unwrap();
    let e = entries[0];
    let pair = src.read(&e).unwrap();
    w.write_pair(e, &pair.rgb.image, &pair.tof.raw).unwrap();
    w.finish().unwrap();
    let back = oresight::source::ReplaySource::open(&rec, false, false)
        .unwrap()
        .read(&e)
        .unwrap();
    assert_eq!(
        back.rgb.image, pair.rgb.image,
        "RGB8 stores the demosaiced image exactly"
    );
    assert_eq!(back.tof.raw, pair.tof.raw, "ToF counts are unmodified");

    let res = tmp.path().join("r.jsonl");
    let out = oresight(&[
        "replay",
        rec.to_str().unwrap(),
        "--results-out",
        res.to_str().unwrap(),
    ]);
    assert!(out.ok, "{}", out.stderr);
    let a = results(&res);
    assert_eq!(a.len(), 1);
    assert!(!a[0]["regions"].as_array().unwrap().is_empty());
}

#[test]
fn not_a_recording_is_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let out = oresight(&["replay", tmp.path().join("nothing").to_str().unwrap()]);
    assert!(!out.ok);
    assert!(
        out.stderr.contains("no such recording directory"),
        "{}",
        out.stderr
    );
    std::fs::write(
        tmp.path().join("recording.toml"),
        "format = \"ore-recording/9\"\n",
    )
    .unwrap();
    let out = oresight(&["replay", tmp.path().to_str().unwrap()]);
    assert!(!out.ok);
    assert!(out.stderr.contains("recording.toml"), "{}", out.stderr);
}

#[test]
fn calibration_of_another_image_size_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let cal = tmp.path().join("cal.toml");
    let text = std::fs::read_to_string(root().join("config/calibration.toml"))
        .unwrap()
        .replace("image_size = [2048, 1536]", "image_size = [1280, 720]");
    let text = text
        .replace("1024.15", "640.15")
        .replace("762.79", "360.79");
    std::fs::write(&cal, text).unwrap();
    let out = oresight(&[
        "replay",
        sim_recording().to_str().unwrap(),
        "--calibration",
        cal.to_str().unwrap(),
    ]);
    assert!(!out.ok);
    assert!(
        out.stderr.contains("1280x720") && out.stderr.contains("2048x1536"),
        "{}",
        out.stderr
    );
}

#[test]
fn check_config_accepts_the_default_and_names_a_misspelt_key() {
    let out = oresight(&["check-config", "config/oresight.toml"]);
    assert!(out.ok, "{}", out.stderr);
    assert!(
        out.stdout.contains("hs = 7.0"),
        "prints the effective config: {}",
        out.stdout
    );
    let tmp = tempfile::tempdir().unwrap();
    let bad = tmp.path().join("bad.toml");
    let text = std::fs::read_to_string(root().join("config/oresight.toml"))
        .unwrap()
        .replace("height_threshold_m", "hieght_threshold_m");
    std::fs::write(&bad, text).unwrap();
    let out = oresight(&["check-config", bad.to_str().unwrap()]);
    assert!(!out.ok);
    assert!(
        out.stderr.contains("hieght_threshold_m") && out.stderr.contains("bad.toml"),
        "{}",
        out.stderr
    );
}

#[test]
fn run_replays_the_embedded_default_and_prints_results() {
    // The default config listens on 127.0.0.1:7878 and :8080: in a
    // namespace of its own, those ports are free.
    common::netns::isolated(
        "run_replays_the_embedded_default_and_prints_results",
        || {
            let out = oresight(&["run"]);
            assert!(out.ok, "{}", out.stderr);
            let lines: Vec<&str> = out.stdout.lines().collect();
            assert_eq!(
                lines.len(),
                3,
                "one JSON line per frame of sim-frames/winze-a"
            );
            for l in lines {
                let v: serde_json::Value = serde_json::from_str(l).unwrap();
                assert_eq!(v["schema"], "ore-result/1");
            }
        },
    );
}

#[test]
fn record_says_how_much_and_which_cameras_it_needs() {
    // Both refusals come before any socket is opened.
    let tmp = tempfile::tempdir().unwrap();
    let out_dir = tmp.path().join("rec");
    let out = oresight(&["record", "--out", out_dir.to_str().unwrap()]);
    assert!(!out.ok);
    assert!(
        out.stderr.contains("--frames N or --seconds S"),
        "{}",
        out.stderr
    );
    let out = oresight(&[
        "record",
        "--out",
        out_dir.to_str().unwrap(),
        "--frames",
        "1",
    ]);
    assert!(!out.ok);
    assert!(out.stderr.contains("`source.rgb.camera`"), "{}", out.stderr);
    assert!(!out_dir.exists(), "nothing is written for a refused record");
}

#[test]
fn libaravis_is_linked() {
    // Asks libaravis for its camera GObject type: no discovery, no network.
    assert_eq!(oresight::source::aravis_linked(), "ArvCamera");
}

#[test]
fn loop_repeats_the_recording_with_rising_sequence_numbers() {
    use oresight::source::Source;
    let mut src = oresight::source::ReplaySource::open(&sim_recording(), false, true).unwrap();
    assert_eq!(src.expected_frames(), None, "a looping replay never ends");
    let seq: Vec<(u64, u64)> = (0..7)
        .map(|_| {
            src.next_pair(&oresight::source::Stop::new())
                .unwrap()
                .map(|p| (p.index, p.rgb.frame_id))
                .unwrap()
        })
        .collect();
    assert_eq!(
        seq,
        vec![(0, 0), (1, 1), (2, 2), (3, 0), (4, 1), (5, 2), (6, 0)]
    );
}

#[test]
fn realtime_paces_by_timestamps_and_counts_as_live() {
    use oresight::source::Source;
    let mut src = oresight::source::ReplaySource::open(&sim_recording(), true, false).unwrap();
    assert!(src.is_live());
    let t = std::time::Instant::now();
    while let Some(p) = src.next_pair(&oresight::source::Stop::new()) {
        p.unwrap();
    }
    // Three pairs 100 ms apart: the last is due 200 ms after the first.
    assert!(
        t.elapsed() >= std::time::Duration::from_millis(195),
        "{:?}",
        t.elapsed()
    );
}

#[test]
fn a_cameras_config_names_the_camera_key_it_lacks_or_gets_wrong() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("cams.toml");
    let cal = root().join("config/calibration.toml");
    let run = |extra: &str| {
        std::fs::write(
            &cfg,
            format!(
                "calibration = {:?}\n[source]\nkind = \"cameras\"\n{extra}",
                cal.to_str().unwrap()
            ),
        )
        .unwrap();
        oresight(&["run", "--config", cfg.to_str().unwrap()])
    };
    let out = run("");
    assert!(!out.ok);
    assert!(
        out.stderr.contains("`source.rgb.camera`") && out.stderr.contains("oresight cameras"),
        "{}",
        out.stderr
    );
    let out = run(
        "[source.rgb]\ncamera = \"1\"\npixel_format = \"Mono8\"\n[source.tof]\ncamera = \"2\"\n",
    );
    assert!(!out.ok);
    assert!(
        out.stderr.contains("`source.rgb.pixel_format`") && out.stderr.contains("BayerRG8"),
        "{}",
        out.stderr
    );
    let out =
        run("[source.rgb]\ncamera = \"1\"\n[source.tof]\ncamera = \"2\"\npacket_size = 100\n");
    assert!(!out.ok);
    assert!(
        out.stderr.contains("`source.tof.packet_size` = 100"),
        "{}",
        out.stderr
    );
    let out = run("[source.rgb]\ncamera = \"1\"\nexposure = 5\n");
    assert!(!out.ok);
    assert!(
        out.stderr.contains("exposure"),
        "a misspelt key is named: {}",
        out.stderr
    );
}

#[test]
fn realtime_loop_keeps_the_frame_period_across_the_seam() {
    use oresight::source::Source;
    let mut src = oresight::source::ReplaySource::open(&sim_recording(), true, true).unwrap();
    let t = std::time::Instant::now();
    for _ in 0..7 {
        src.next_pair(&oresight::source::Stop::new())
            .unwrap()
            .unwrap();
    }
    // Seven pairs 100 ms apart, across two seams of the 3-pair recording.
    assert!(
        t.elapsed() >= std::time::Duration::from_millis(595),
        "{:?}",
        t.elapsed()
    );
}

/// Two replays of one recording publish the same results, to the last digit
/// (latency aside): operators diff result files, and tests compare them.
#[test]
fn replay_results_are_reproducible() {
    let runs: Vec<Vec<serde_json::Value>> = (0..2)
        .map(|_| {
            let run = replay_to_temp(&sim_recording());
            assert!(run.out.ok, "{}", run.out.stderr);
            let mut r = results(&run.results());
            r.iter_mut().for_each(|v| {
                v.as_object_mut().unwrap().remove("latency_ms");
            });
            r
        })
        .collect();
    assert_eq!(runs[0], runs[1]);
}

/// The paper's method end to end: mean-shift, edge merging and region
/// classification. Results carry the edge-length feature, labels cover
/// regions' own outlines, and the tallest rocks are found.
/// Issue 7's targets on the committed recording (the default method, floor
/// in `auto` mode), each loosened a little so that a change of scheduling
/// or platform does not flake: measured 1.0 ore F1, 1.0 pile F1, 1.0
/// class accuracy, 0.931 IoU, 0.84 cm, 6.8%, 2.9 mm, 0.002 deg, 0.0 mm.
#[test]
fn replay_meets_the_rock_targets_on_the_committed_recording() {
    let rec = sim_recording();
    let run = replay_to_temp(&rec);
    assert!(run.out.ok, "{}", run.out.stderr);
    let (score, _) = evaluate_json(
        &[
            "--recording",
            rec.to_str().unwrap(),
            "--results",
            run.results().to_str().unwrap(),
            "--labels",
            run.labels().to_str().unwrap(),
        ],
        &run.dir.path().join("score.json"),
    );
    let o = &score["overall"];
    let f = |k: &str| o[k].as_f64().unwrap_or_else(|| panic!("{k} in {o}"));
    for (k, lo) in [
        ("ore_f1", 0.9),
        ("pile_f1", 0.85),
        ("class_accuracy", 0.95),
        ("mean_iou_matched_ore", 0.87),
    ] {
        assert!(f(k) >= lo, "{k} = {} < {lo}", f(k));
    }
    for (k, hi) in [
        ("ore_height_mae_m", 0.02),
        ("ore_volume_mean_rel_err", 0.12),
        ("ore_centroid_floor_mean_err_m", 0.015),
        ("floor_mean_angle_deg", 0.2),
        ("floor_mean_dist_m", 0.005),
    ] {
        assert!(f(k) <= hi, "{k} = {} > {hi}", f(k));
    }
}

#[test]
fn replay_with_mean_shift_regions() {
    let rec = sim_recording();
    let dir = tempfile::tempdir().unwrap();
    let (res, lab) = (dir.path().join("r.jsonl"), dir.path().join("lab"));
    let out = oresight(&[
        "replay",
        rec.to_str().unwrap(),
        "--segmenter",
        "mean-shift",
        "--results-out",
        res.to_str().unwrap(),
        "--labels-out",
        lab.to_str().unwrap(),
    ]);
    assert!(out.ok, "{}", out.stderr);
    let results = results(&res);
    assert_eq!(results.len(), 3);
    let layout = Layout::new(&rec);
    let mut found = 0;
    for r in &results {
        let regions = r["regions"].as_array().unwrap();
        assert!(!regions.is_empty(), "frame {} finds rocks", r["frame"]);
        for g in regions {
            let e = g["edge_short_ratio"].as_f64();
            assert!(e.is_none_or(|e| (0.0..=1.0).contains(&e)), "{g}");
        }
        // The tallest true rock of the frame is mostly covered by one rock.
        let idx = r["frame"].as_u64().unwrap();
        let truth = recording::read_label_png(&layout.truth_labels(idx)).unwrap();
        let ours = recording::read_label_png(&lab.join(format!("{idx:06}.png"))).unwrap();
        let tallest = recording::read_truth(&layout, idx)
            .unwrap()
            .instances
            .into_iter()
            .max_by(|a, b| a.height_m.total_cmp(&b.height_m))
            .unwrap();
        let mut overlap: HashMap<u16, u64> = HashMap::new();
        let mut size = 0;
        for (t, o) in truth.pixels().zip(ours.pixels()) {
            if t.0[0] as u32 == tallest.id {
                size += 1;
                if o.0[0] > 0 {
                    *overlap.entry(o.0[0]).or_default() += 1;
                }
            }
        }
        let best = overlap.values().copied().max().unwrap_or(0);
        found += (best * 2 > size) as u32;
    }
    assert!(
        found >= 2,
        "the tallest rock is found in {found} of 3 frames"
    );
}

/// A recording whose own calibration differs from the one in use is
/// replayed, with a warning that names the file and says what to pass.
#[test]
fn replay_warns_when_the_recording_is_from_another_rig() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = tmp.path().join("rec");
    copy_dir(&sim_recording(), &rec);
    let same = oresight(&[
        "replay",
        rec.to_str().unwrap(),
        "--results-out",
        "/dev/null",
    ]);
    assert!(same.ok, "{}", same.stderr);
    assert!(!same.stderr.contains("another rig"), "{}", same.stderr);
    // Move the ToF camera 15 cm: another rig.
    let cal = rec.join("truth/calibration.toml");
    let text = std::fs::read_to_string(&cal).unwrap();
    let moved: String = text
        .lines()
        .map(|l| {
            if l.starts_with("t_mm") {
                "t_mm = [151.58, 54.69, 4.04]".to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(&cal, moved).unwrap();
    let other = oresight(&[
        "replay",
        rec.to_str().unwrap(),
        "--results-out",
        "/dev/null",
    ]);
    assert!(other.ok, "{}", other.stderr);
    assert!(
        other.stderr.contains("another rig") && other.stderr.contains("calibration.toml"),
        "{}",
        other.stderr
    );
}

/// With `classify.grizzly_aperture_m` set, every rock says whether its
/// smallest cross-section fits the openings; without it, none does.
#[test]
fn grizzly_aperture_gives_every_rock_its_verdict() {
    let rec = sim_recording();
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("grizzly.toml");
    let text = std::fs::read_to_string(root().join("config/oresight.toml")).unwrap();
    assert!(text.contains("# grizzly_aperture_m = 0.35"));
    std::fs::write(
        &cfg,
        text.replace("# grizzly_aperture_m = 0.35", "grizzly_aperture_m = 0.35"),
    )
    .unwrap();
    let cal = root().join("config/calibration.toml");
    let run = |config: &std::path::Path| {
        let config = config.to_str().unwrap();
        let run = replay_to_temp_with(
            &rec,
            &["--config", config, "--calibration", cal.to_str().unwrap()],
        );
        assert!(run.out.ok, "{}", run.out.stderr);
        results(&run.results())
    };
    let (mut passing, mut stuck) = (0, 0);
    for r in run(&cfg) {
        for g in r["regions"].as_array().unwrap() {
            let mut size: Vec<f64> = g["size_m"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            size.sort_by(f64::total_cmp);
            let passes = g["passes_grizzly"].as_bool().expect("a verdict per rock");
            assert_eq!(passes, size[1] < 0.35, "{g}");
            if passes {
                passing += 1;
            } else {
                stuck += 1;
            }
        }
    }
    assert!(passing > 0 && stuck > 0, "{passing} pass, {stuck} stuck");
    for r in run(&root().join("config/oresight.toml")) {
        for g in r["regions"].as_array().unwrap() {
            assert!(g.get("passes_grizzly").is_none(), "{g}");
        }
    }
}

#[test]
fn a_realtime_replay_waiting_out_a_long_gap_stops_when_asked() {
    use oresight::source::{Source, Stop};
    // Frame 1 stamped a day after frame 0: the wait is capped, and a stop
    // ends it (a daemon must answer SIGTERM whatever the timestamps say).
    let tmp = tempfile::tempdir().unwrap();
    let rec = tmp.path().join("gap");
    for sub in ["rgb", "tof"] {
        std::fs::create_dir_all(rec.join(sub)).unwrap();
        for i in 0..2 {
            std::fs::copy(
                sim_recording().join(format!("{sub}/{i:06}.png")),
                rec.join(format!("{sub}/{i:06}.png")),
            )
            .unwrap();
        }
    }
    std::fs::copy(
        sim_recording().join("recording.toml"),
        rec.join("recording.toml"),
    )
    .unwrap();
    std::fs::write(
        rec.join("frames.csv"),
        "index,rgb_ts_ns,tof_ts_ns\n0,0,0\n1,86400000000000,86400000000000\n",
    )
    .unwrap();
    let mut src = oresight::source::ReplaySource::open(&rec, true, false).unwrap();
    let stop = Stop::new();
    src.next_pair(&stop).unwrap().unwrap();
    let s = stop.clone();
    let waiter = std::thread::spawn(move || src.next_pair(&s).is_none());
    std::thread::sleep(std::time::Duration::from_millis(50));
    stop.set();
    assert!(waiter.join().unwrap(), "the stopped wait returns no pair");
}

#[test]
fn sigint_drains_the_pipeline_and_leaves_whole_results() {
    let tmp = tempfile::tempdir().unwrap();
    let res = tmp.path().join("r.jsonl");
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_oresight"))
        .args(["replay", "--realtime", "--loop", "--results-out"])
        .arg(&res)
        .arg(root().join("sim-frames/winze-a"))
        .current_dir(root())
        .env("ORESIGHT_LOG", "warn")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t = std::time::Instant::now();
    while std::fs::read_to_string(&res).map_or(0, |s| s.lines().count()) < 5 {
        assert!(
            t.elapsed() < std::time::Duration::from_secs(30),
            "no results"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let st = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "SIGINT is a clean stop:\n{err}");
    let text = std::fs::read_to_string(&res).unwrap();
    assert!(text.ends_with('\n'), "the last line is whole");
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("every line one whole object"))
        .collect();
    let published: usize = err
        .split("frames ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("a summary on stderr:\n{err}"));
    assert_eq!(
        lines.len(),
        published,
        "every result the summary counts is in the file"
    );
    assert!(published >= 5);
}
