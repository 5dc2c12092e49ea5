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

/// Per-label pixel count, bounding box (inclusive-exclusive) and centroid
/// of a label image, counted here rather than taken from the result.
fn label_stats(
    labels: &image::ImageBuffer<image::Luma<u16>, Vec<u16>>,
) -> HashMap<u32, (u64, [u32; 4], [f64; 2])> {
    let mut s: HashMap<u32, (u64, [u32; 4], [f64; 2])> = HashMap::new();
    for (x, y, p) in labels.enumerate_pixels().filter(|(_, _, p)| p.0[0] > 0) {
        let e = s
            .entry(p.0[0] as u32)
            .or_insert((0, [u32::MAX, u32::MAX, 0, 0], [0.0; 2]));
        e.0 += 1;
        e.1 = [
            e.1[0].min(x),
            e.1[1].min(y),
            e.1[2].max(x + 1),
            e.1[3].max(y + 1),
        ];
        e.2[0] += x as f64;
        e.2[1] += y as f64;
    }
    for e in s.values_mut() {
        e.2 = [e.2[0] / e.0 as f64, e.2[1] / e.0 as f64];
    }
    s
}

/// The true instance a region overlaps best and their IoU.
fn best_truth(
    truth: &image::ImageBuffer<image::Luma<u16>, Vec<u16>>,
    ours: &image::ImageBuffer<image::Luma<u16>, Vec<u16>>,
    id: u32,
) -> Option<(u32, f64)> {
    let (mut joint, mut size_t, mut size_o): (HashMap<u32, u64>, HashMap<u32, u64>, u64) =
        Default::default();
    for (t, o) in truth.pixels().zip(ours.pixels()) {
        let t = t.0[0] as u32;
        *size_t.entry(t).or_default() += 1;
        if o.0[0] as u32 == id {
            size_o += 1;
            if t > 0 {
                *joint.entry(t).or_default() += 1;
            }
        }
    }
    joint
        .iter()
        .map(|(&t, &n)| (t, n as f64 / (size_t[&t] + size_o - n) as f64))
        .max_by(|a, b| a.1.total_cmp(&b.1))
}

/// The committed recording replayed end to end: one result per frame pair,
/// in the spec's shape, checked against what the simulator put there (its
/// floor plane and range noise, each rock's class and height) and against
/// the label images the replay wrote (areas, boxes, centroids).
#[test]
fn sim_frames_replay_end_to_end() {
    let rec = sim_recording();
    let started = std::time::Instant::now();
    let run = replay_to_temp(&rec);
    let wall_ms = started.elapsed().as_secs_f64() * 1000.0;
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
    let mut matched = 0;
    for (r, e) in results.iter().zip(&entries) {
        assert_eq!(r["schema"], "ore-result/1");
        assert_eq!(r["frame"].as_u64(), Some(e.index));
        assert_eq!(r["rgb_ts_ns"].as_u64(), Some(e.rgb_ts_ns));
        assert_eq!(r["tof_ts_ns"].as_u64(), Some(e.tof_ts_ns));
        // Milliseconds, within the life of the process that measured it.
        let latency = r["latency_ms"].as_f64().unwrap();
        assert!(
            latency > 1.0 && latency < wall_ms,
            "latency {latency} ms in a run of {wall_ms:.0} ms"
        );

        // The floor the simulator rendered: the same plane, normal towards
        // the cameras, and a residual at the rendered range noise
        // (1 mm + 0.8 mm per metre, 5 mm at the winze's 5 m).
        let truth = recording::read_truth(&layout, e.index).unwrap();
        let tf = truth.floor.clone().expect("the simulator writes its floor");
        let floor = &r["floor"];
        let n: Vec<f64> = floor["normal"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let cos: f64 = n.iter().zip(tf.normal).map(|(a, b)| a * b).sum();
        let angle = cos.clamp(-1.0, 1.0).acos().to_degrees();
        assert!(
            angle < 0.2,
            "floor normal {n:?} is {angle:.3} deg off the truth"
        );
        let d = floor["d_m"].as_f64().unwrap();
        assert!(
            (d - tf.d_m).abs() < 0.005,
            "floor d {d} m, truth {}",
            tf.d_m
        );
        let noise = 0.001 + 0.0008 * tf.d_m;
        let rms = floor["rms_m"].as_f64().unwrap();
        assert!(
            (0.7 * noise..1.3 * noise).contains(&rms),
            "floor RMS {rms} m for a range noise of {noise} m"
        );

        // The label image holds exactly the listed ids, with their areas,
        // boxes and centroids.
        let labels = recording::read_label_png(&lab.join(format!("{:06}.png", e.index))).unwrap();
        assert_eq!(labels.dimensions(), (2048, 1536));
        let stats = label_stats(&labels);
        let regions = r["regions"].as_array().unwrap();
        let listed: BTreeSet<u32> = regions
            .iter()
            .map(|g| g["id"].as_u64().unwrap() as u32)
            .collect();
        assert_eq!(listed, stats.keys().copied().collect::<BTreeSet<_>>());
        let truth_png = recording::read_label_png(&layout.truth_labels(e.index)).unwrap();
        for g in regions {
            for f in REGION_FIELDS {
                assert!(g.get(*f).is_some(), "region field {f} missing: {g}");
            }
            let id = g["id"].as_u64().unwrap() as u32;
            let (area, bbox, centroid) = stats[&id];
            assert_eq!(g["area_px"].as_u64(), Some(area), "{g}");
            let b: Vec<u64> = g["bbox_px"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_u64().unwrap())
                .collect();
            assert_eq!(b, bbox.map(u64::from), "{g}");
            for k in 0..2 {
                let c = g["centroid_px"][k].as_f64().unwrap();
                assert!((c - centroid[k]).abs() < 1e-6, "{g}");
            }
            // A region that is one true rock has its class and its height.
            let Some((t, iou)) = best_truth(&truth_png, &labels, id) else {
                continue;
            };
            if iou < 0.5 {
                continue;
            }
            let inst = truth.instances.iter().find(|i| i.id == t).unwrap();
            assert_eq!(g["class"].as_str(), Some(inst.class.as_str()), "{g}");
            let h = g["height_m"].as_f64().unwrap();
            assert!(
                (h - inst.height_m).abs() < 0.03,
                "frame {}: region {id} is {h:.3} m high, true rock {t} {:.3} m",
                e.index,
                inst.height_m
            );
            matched += 1;
        }
    }
    assert!(matched >= 12, "{matched} regions matched a true rock");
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

/// The first `n` pairs of the committed recording, copied as they are.
fn first_pairs(n: usize, to: &std::path::Path) {
    let from = sim_recording();
    for sub in ["rgb", "tof", "truth"] {
        std::fs::create_dir_all(to.join(sub)).unwrap();
    }
    for i in 0..n {
        for f in ["rgb", "tof"].map(|s| format!("{s}/{i:06}.png")) {
            std::fs::copy(from.join(&f), to.join(&f)).unwrap();
        }
    }
    for f in ["recording.toml", "truth/calibration.toml"] {
        std::fs::copy(from.join(f), to.join(f)).unwrap();
    }
    let csv = std::fs::read_to_string(from.join("frames.csv")).unwrap();
    let head: Vec<&str> = csv.lines().take(n + 1).collect();
    std::fs::write(to.join("frames.csv"), head.join("\n") + "\n").unwrap();
}

/// A recording stored as RGB8 (the demosaiced image) replays to the same
/// results and labels as the BayerRG8 recording it came from.
#[test]
fn rgb8_recording_replays_like_bayer() {
    let tmp = tempfile::tempdir().unwrap();
    let bayer = tmp.path().join("bayer");
    first_pairs(1, &bayer);
    let src = oresight::source::ReplaySource::open(&bayer, false, false).unwrap();
    let mut meta = src.meta().clone();
    meta.rgb.pixel_format = recording::RgbPixelFormat::RGB8;
    let rec = tmp.path().join("rgb8");
    let mut w = oresight::record::RecordingWriter::create(&rec, meta).unwrap();
    let e = recording::read_frames_csv(src.layout()).unwrap()[0];
    let pair = src.read(&e).unwrap();
    w.write_pair(e, &pair.rgb.image, &pair.tof.raw).unwrap();
    w.finish().unwrap();
    std::fs::create_dir_all(rec.join("truth")).unwrap();
    std::fs::copy(
        bayer.join("truth/calibration.toml"),
        rec.join("truth/calibration.toml"),
    )
    .unwrap();
    let back = oresight::source::ReplaySource::open(&rec, false, false)
        .unwrap()
        .read(&e)
        .unwrap();
    assert_eq!(
        back.rgb.image, pair.rgb.image,
        "RGB8 stores the demosaiced image exactly"
    );
    assert_eq!(back.tof.raw, pair.tof.raw, "ToF counts are unmodified");

    let replay = |rec: &std::path::Path| {
        let run = replay_to_temp(rec);
        assert!(run.out.ok, "{}", run.out.stderr);
        let mut r = results(&run.results());
        r.iter_mut().for_each(|v| {
            v.as_object_mut().unwrap().remove("latency_ms");
        });
        let labels = recording::read_label_png(&run.labels().join("000000.png")).unwrap();
        (r, labels)
    };
    let (from_rgb8, labels_rgb8) = replay(&rec);
    let (from_bayer, labels_bayer) = replay(&bayer);
    assert_eq!(from_rgb8.len(), 1);
    assert!(!from_bayer[0]["regions"].as_array().unwrap().is_empty());
    assert_eq!(from_rgb8, from_bayer, "the same results, latency aside");
    assert!(labels_rgb8 == labels_bayer, "the same label image");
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

/// Realtime pacing itself is tested with an injected clock
/// (`source::pace`); here, that a realtime replay counts as live (so the
/// capture stage drops rather than waits) and a plain one does not.
#[test]
fn realtime_counts_as_live() {
    use oresight::source::Source;
    for realtime in [false, true] {
        let src = oresight::source::ReplaySource::open(&sim_recording(), realtime, false).unwrap();
        assert_eq!(src.is_live(), realtime);
        assert_eq!(src.holds_latest(), realtime);
    }
}

/// A loop of one frame comes due all at once, pass after pass: each pass's
/// pair is handed on in turn, none passed over for a "newer" one stamped
/// alike (which once ended the loop at its first frame).
#[test]
fn a_realtime_loop_of_one_frame_repeats_it() {
    use oresight::source::{ReplaySource, Source, Stop};
    let tmp = tempfile::tempdir().unwrap();
    let rec = tmp.path().join("one");
    cycled_recording(1, 100, &rec);
    let mut src = ReplaySource::open(&rec, true, true).unwrap();
    let stop = Stop::new();
    for k in 0..3 {
        let pair = src.next_pair(&stop).expect("the loop goes on").unwrap();
        assert_eq!(pair.index, k);
    }
    assert_eq!(src.dropped(), 0);
}

/// A real-time replay keeps only the newest pair come due, as the camera
/// source does, across a loop's seam too: pairs that came due while the
/// pipeline was busy are passed over and counted, and the one handed on
/// has waited at most as long as a camera's would (its `arrived` is when
/// it came due). The sleeps stand for a busy pipeline; every choice has
/// 300 ms of slack either side.
#[test]
fn a_realtime_replay_hands_on_the_newest_pair_come_due() {
    use oresight::source::{ReplaySource, Source, Stop};
    use std::time::{Duration, Instant};
    let tmp = tempfile::tempdir().unwrap();
    let rec = tmp.path().join("slow");
    cycled_recording(3, 500, &rec);
    let mut src = ReplaySource::open(&rec, true, true).unwrap();
    let stop = Stop::new();
    let mut next = || src.next_pair(&stop).unwrap().unwrap();
    let t0 = Instant::now();
    assert_eq!(next().index, 0);
    // 1.2 s on: 1 (due at 0.5 s) and 2 (1 s) have come due, the next
    // pass's 0 (1.5 s) not yet.
    std::thread::sleep(Duration::from_millis(1200).saturating_sub(t0.elapsed()));
    let p = next();
    assert_eq!(p.index, 2, "the newest due");
    let waited = p.arrived.duration_since(t0);
    assert!(
        waited >= Duration::from_millis(990) && waited < Duration::from_millis(1200),
        "arrived {waited:?} after the start, not when it came due (1 s)"
    );
    // 2.2 s on: the second pass's 0 (1.5 s) and 1 (2 s) are due, its 2
    // (2.5 s) not.
    std::thread::sleep(Duration::from_millis(2200).saturating_sub(t0.elapsed()));
    assert_eq!(next().index, 4, "the second pass's 1");
    assert_eq!(src.dropped(), 2, "1 and the second pass's 0 passed over");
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
    let score = run.score(&rec);
    assert_rock_targets(&score["overall"]);
}

/// Issue 7's targets, each loosened a little so that a change of
/// scheduling or platform does not flake.
fn assert_rock_targets(o: &serde_json::Value) {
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
    // Every rock there returns depth, and the flanks grazing to the ToF
    // camera belong to listed regions: no patch without depth is reported.
    assert_eq!(o["no_depth"]["patches"], 0, "{}", o["no_depth"]);
}

/// The same targets when the calibration in use is not the simulator's
/// true one but what `oresight calibrate` makes of 8 simulated board views
/// of the same rig: calibration error reaches the accuracy figures.
#[test]
fn replay_with_a_calibration_from_calibrate_meets_the_rock_targets() {
    let tmp = tempfile::tempdir().unwrap();
    let views = tmp.path().join("views");
    let o = oresight(&[
        "simulate",
        "calibration",
        "--out",
        views.to_str().unwrap(),
        "--views",
        "8",
        "--seed",
        "3",
        "--rig-seed",
        "1",
    ]);
    assert!(o.ok, "{}", o.stderr);
    let cal = tmp.path().join("calibration.toml");
    let o = oresight(&[
        "calibrate",
        views.to_str().unwrap(),
        "--out",
        cal.to_str().unwrap(),
    ]);
    assert!(o.ok, "{}", o.stderr);
    let truth = sim_recording().join("truth/calibration.toml");
    let (s, _) = evaluate_json(
        &[
            "--calibration-truth",
            truth.to_str().unwrap(),
            "--calibration",
            cal.to_str().unwrap(),
        ],
        &tmp.path().join("cal.json"),
    );
    let t = s["translation_err_mm"].as_f64().unwrap();
    assert!(t > 0.0, "an estimate, not the truth file: {s}");
    let rec = sim_recording();
    let run = replay_to_temp_with(&rec, &["--calibration", cal.to_str().unwrap()]);
    assert!(run.out.ok, "{}", run.out.stderr);
    let score = run.score(&rec);
    eprintln!("calibration: {s}\nrocks: {}", score["overall"]);
    assert_rock_targets(&score["overall"]);
}

/// `--segmenter mean-shift` carries the paper's edge feature, and it tells
/// the classes apart as the truth has them: every region that is one true
/// pile (IoU >= 0.5) has a short-edge ratio at or over the config's
/// `edge_short_ratio_pile` (0.3), every one that is one true ore rock is
/// under it. (Measured: piles 0.48 to 0.80, ore 0.00 to 0.15.)
#[test]
fn replay_with_mean_shift_regions() {
    let rec = sim_recording();
    let run = replay_to_temp_with(&rec, &["--segmenter", "mean-shift"]);
    assert!(run.out.ok, "{}", run.out.stderr);
    let results = results(&run.results());
    assert_eq!(results.len(), 3);
    let layout = Layout::new(&rec);
    let (mut piles, mut ore) = (0, 0);
    for r in &results {
        let idx = r["frame"].as_u64().unwrap();
        let truth = recording::read_label_png(&layout.truth_labels(idx)).unwrap();
        let ours = recording::read_label_png(&run.labels().join(format!("{idx:06}.png"))).unwrap();
        let instances = recording::read_truth(&layout, idx).unwrap().instances;
        for g in r["regions"].as_array().unwrap() {
            let id = g["id"].as_u64().unwrap() as u32;
            let Some((t, iou)) = best_truth(&truth, &ours, id).filter(|m| m.1 >= 0.5) else {
                continue;
            };
            let class = &instances.iter().find(|i| i.id == t).unwrap().class;
            let ratio = g["edge_short_ratio"]
                .as_f64()
                .unwrap_or_else(|| panic!("frame {idx}: no edge feature for {g}"));
            if class == "pile" {
                assert!(
                    ratio >= 0.3,
                    "frame {idx}: pile {t} (IoU {iou:.2}) has {ratio:.3}"
                );
                piles += 1;
            } else {
                assert!(
                    ratio < 0.3,
                    "frame {idx}: ore {t} (IoU {iou:.2}) has {ratio:.3}"
                );
                ore += 1;
            }
        }
    }
    assert!(
        piles >= 3 && ore >= 10,
        "{piles} piles and {ore} ore rocks checked"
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
fn sigint_and_sigterm_drain_the_pipeline_and_leave_whole_results() {
    for signal in ["-INT", "-TERM"] {
        drains_on(signal);
    }
}

/// `replay --realtime --loop` stopped by `signal` after 5 results: a clean
/// exit with a summary, every counted result whole in the file.
fn drains_on(signal: &str) {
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
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{signal} is a clean stop:\n{err}");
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

/// A recording of `n` pairs `period_ms` apart, cycling through the
/// committed recording's three.
fn cycled_recording(n: usize, period_ms: u64, to: &std::path::Path) {
    let from = sim_recording();
    for sub in ["rgb", "tof"] {
        std::fs::create_dir_all(to.join(sub)).unwrap();
    }
    let mut csv = String::from("index,rgb_ts_ns,tof_ts_ns\n");
    for i in 0..n {
        for sub in ["rgb", "tof"] {
            std::fs::copy(
                from.join(format!("{sub}/{:06}.png", i % 3)),
                to.join(format!("{sub}/{i:06}.png")),
            )
            .unwrap();
        }
        let ts = 1_000_000_000 + i as u64 * period_ms * 1_000_000;
        csv.push_str(&format!("{i},{ts},{}\n", ts + 2_000_000));
    }
    std::fs::write(to.join("frames.csv"), csv).unwrap();
    std::fs::copy(from.join("recording.toml"), to.join("recording.toml")).unwrap();
}

/// The number before `word` in the summary line on stderr.
fn summary_count(stderr: &str, word: &str) -> u64 {
    let line = stderr
        .lines()
        .find(|l| l.contains(" published, "))
        .unwrap_or_else(|| panic!("no summary in:\n{stderr}"));
    let before = line.split(word).next().unwrap().trim_end();
    let n = before.rsplit([' ', ',']).next().unwrap();
    n.parse()
        .unwrap_or_else(|_| panic!("no count before {word:?} in {line:?}"))
}

/// A realtime replay is a live source: pairs stamped 10 ms apart (100 fps)
/// arrive faster than full-resolution analysis (hundreds of ms a pair), so
/// the capture stage drops the oldest and counts them. Every pair is
/// either published or counted as dropped, published ones stay in order,
/// and the newest pair (the last) is never the one dropped.
#[test]
fn a_realtime_replay_faster_than_analysis_drops_the_oldest_and_counts_them() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = tmp.path().join("fast");
    cycled_recording(30, 10, &rec);
    let res = tmp.path().join("r.jsonl");
    let out = oresight(&[
        "replay",
        rec.to_str().unwrap(),
        "--realtime",
        "--results-out",
        res.to_str().unwrap(),
    ]);
    assert!(out.ok, "{}", out.stderr);
    let (published, dropped) = (
        summary_count(&out.stderr, "published"),
        summary_count(&out.stderr, "dropped"),
    );
    let frames: Vec<u64> = results(&res)
        .iter()
        .map(|r| r["frame"].as_u64().unwrap())
        .collect();
    assert_eq!(frames.len() as u64, published, "{}", out.stderr);
    assert!(dropped > 0, "nothing dropped: {}", out.stderr);
    assert_eq!(published + dropped, 30, "{}", out.stderr);
    assert!(frames.windows(2).all(|w| w[0] < w[1]), "{frames:?}");
    assert_eq!(
        frames.last(),
        Some(&29),
        "the newest pair survives: {frames:?}"
    );
}

/// Replays the committed recording with `config`: its results.
fn replay_with_config(config: &std::path::Path) -> Vec<serde_json::Value> {
    let cal = root().join("config/calibration.toml");
    let run = replay_to_temp_with(
        &sim_recording(),
        &[
            "--config",
            config.to_str().unwrap(),
            "--calibration",
            cal.to_str().unwrap(),
        ],
    );
    assert!(run.out.ok, "{}", run.out.stderr);
    results(&run.results())
}

fn floor_of(r: &serde_json::Value) -> ([f64; 3], f64) {
    let f = &r["floor"];
    let n: Vec<f64> = f["normal"]
        .as_array()
        .unwrap_or_else(|| panic!("no floor in {r}"))
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    ([n[0], n[1], n[2]], f["d_m"].as_f64().unwrap())
}

fn tallest(r: &serde_json::Value) -> f64 {
    r["regions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g["height_m"].as_f64().unwrap())
        .fold(0.0, f64::max)
}

/// `floor.mode = "fixed"` through the pipeline: every result carries the
/// configured plane, and heights are measured from it: the same plane
/// moved 5 cm towards the cameras makes the tallest rock of every frame
/// 5 cm lower.
#[test]
fn a_fixed_floor_is_the_plane_every_result_measures_from() {
    let tmp = tempfile::tempdir().unwrap();
    let tf = recording::read_truth(&Layout::new(sim_recording()), 0)
        .unwrap()
        .floor
        .unwrap();
    let fixed = |d: f64| {
        config_with_floor(
            tmp.path(),
            None,
            &format!(
                "mode = \"fixed\"\nnormal = [{}, {}, {}]\nd_m = {d}",
                tf.normal[0], tf.normal[1], tf.normal[2]
            ),
        )
    };
    let at_truth = replay_with_config(&fixed(tf.d_m));
    let raised = replay_with_config(&fixed(tf.d_m - 0.05));
    assert_eq!(at_truth.len(), 3);
    for (a, b) in at_truth.iter().zip(&raised) {
        let (n, d) = floor_of(a);
        for k in 0..3 {
            assert!(
                (n[k] - tf.normal[k]).abs() < 1e-9,
                "{n:?} vs {:?}",
                tf.normal
            );
        }
        assert!((d - tf.d_m).abs() < 1e-9, "d {d}");
        assert!((floor_of(b).1 - (tf.d_m - 0.05)).abs() < 1e-9);
        let (ha, hb) = (tallest(a), tallest(b));
        assert!(
            (ha - hb - 0.05).abs() < 0.01,
            "frame {}: tallest {ha:.3} m, {hb:.3} m over the raised floor",
            a["frame"]
        );
    }
}

/// `floor.mode = "points"` through the pipeline: marks surveyed on the
/// true floor give every result that plane, its normal towards the cameras.
#[test]
fn floor_marks_give_every_result_their_plane() {
    let tmp = tempfile::tempdir().unwrap();
    let tf = recording::read_truth(&Layout::new(sim_recording()), 0)
        .unwrap()
        .floor
        .unwrap();
    let n = tf.normal;
    // Four points of the plane n.X + d = 0 in front of the cameras.
    let marks: Vec<String> = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.2, 0.8)]
        .iter()
        .map(|&(x, y): &(f64, f64)| {
            let z = -(tf.d_m + n[0] * x + n[1] * y) / n[2];
            format!("[{x}, {y}, {z}]")
        })
        .collect();
    let cfg = config_with_floor(
        tmp.path(),
        None,
        &format!("mode = \"points\"\nmarks_m = [{}]", marks.join(", ")),
    );
    let got = replay_with_config(&cfg);
    assert_eq!(got.len(), 3);
    for r in &got {
        let (normal, d) = floor_of(r);
        for k in 0..3 {
            assert!((normal[k] - n[k]).abs() < 1e-6, "{normal:?} vs {n:?}");
        }
        assert!((d - tf.d_m).abs() < 1e-6, "d {d} vs {}", tf.d_m);
    }
}

/// `replay --overlay-out`: one half-size picture per frame in which every
/// rock's outline is drawn in its class's colour (ore green, pile orange),
/// a red cross marks each crack point where the calibration projects it,
/// and the rest is the camera's image.
#[test]
fn the_overlay_draws_each_rock_in_its_class_colour_and_its_crack_point() {
    let rec = sim_recording();
    let tmp = tempfile::tempdir().unwrap();
    let ov = tmp.path().join("ov");
    let run = replay_to_temp_with(&rec, &["--overlay-out", ov.to_str().unwrap()]);
    assert!(run.out.ok, "{}", run.out.stderr);
    let cal = oresight::calib::load_calibration(&root().join("config/calibration.toml")).unwrap();
    let src = oresight::source::ReplaySource::open(&rec, false, false).unwrap();
    let (mut ore_px, mut pile_px) = (0, 0);
    for r in results(&run.results()) {
        let idx = r["frame"].as_u64().unwrap();
        let pic = image::open(ov.join(format!("{idx:06}.jpg")))
            .unwrap()
            .to_rgb8();
        assert_eq!(pic.dimensions(), (1024, 768));
        let labels =
            recording::read_label_png(&run.labels().join(format!("{idx:06}.png"))).unwrap();
        let class: HashMap<u16, String> = r["regions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|g| {
                (
                    g["id"].as_u64().unwrap() as u16,
                    g["class"].as_str().unwrap().to_string(),
                )
            })
            .collect();
        // Outline pixels: the 3x3 source block from (2x, 2y) holds two
        // labels. The mean
        // colour over each class's outline is that class's colour.
        let mut sums: HashMap<&str, ([f64; 3], u64)> = HashMap::new();
        let mut plain = (0.0, 0u64);
        let frame = src.read(&src.entries()[idx as usize]).unwrap().rgb.image;
        let small =
            image::imageops::resize(&frame, 1024, 768, image::imageops::FilterType::Triangle);
        for y in 0..767u32 {
            for x in 0..1023u32 {
                let block: BTreeSet<u16> = (0..=2)
                    .flat_map(|dy| (0..=2).map(move |dx| (2 * x + dx, 2 * y + dy)))
                    .map(|(u, v)| labels.get_pixel(u, v).0[0])
                    .collect();
                let p = pic.get_pixel(x, y).0.map(f64::from);
                if block.len() == 1 && block.contains(&0) {
                    let s = small.get_pixel(x, y).0.map(f64::from);
                    plain.0 += (0..3).map(|k| (p[k] - s[k]).abs()).sum::<f64>() / 3.0;
                    plain.1 += 1;
                    continue;
                }
                if block.len() < 2 {
                    continue;
                }
                let Some(c) = block.iter().find_map(|l| class.get(l)) else {
                    continue;
                };
                if block.iter().filter(|l| class.contains_key(l)).count() > 1 {
                    continue; // between two rocks: either colour
                }
                let e = sums.entry(c.as_str()).or_insert(([0.0; 3], 0));
                (0..3).for_each(|k| e.0[k] += p[k]);
                e.1 += 1;
            }
        }
        let mean = |c: &str| sums.get(c).map(|(s, n)| s.map(|v| v / *n as f64));
        if let Some(m) = mean("ore") {
            assert!(
                m[1] > m[0] + 60.0 && m[1] > m[2] + 60.0,
                "frame {idx}: ore outline {m:?}"
            );
            ore_px += sums["ore"].1;
        }
        if let Some(m) = mean("pile") {
            assert!(
                m[0] > m[1] + 30.0 && m[1] > m[2] + 30.0,
                "frame {idx}: pile outline {m:?}"
            );
            pile_px += sums["pile"].1;
        }
        let off = plain.0 / plain.1 as f64;
        assert!(
            off < 6.0,
            "frame {idx}: floor away from outlines is {off:.1} off the image"
        );
        for g in r["regions"].as_array().unwrap() {
            let c: Vec<f64> = g["crack_point_m"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let px = cal
                .rgb
                .project(&nalgebra::Point3::new(c[0], c[1], c[2]))
                .unwrap();
            let (cx, cy) = ((px.x / 2.0) as i64, (px.y / 2.0) as i64);
            // Along the cross's arms (not its centre, where an outline may
            // pass), red stands out from green and blue.
            let arms: Vec<[f64; 3]> = (3..=6)
                .flat_map(|d| [(cx + d, cy), (cx - d, cy), (cx, cy + d), (cx, cy - d)])
                .filter(|&(x, y)| (0..1024).contains(&x) && (0..768).contains(&y))
                .map(|(x, y)| pic.get_pixel(x as u32, y as u32).0.map(f64::from))
                .collect();
            let redness =
                arms.iter().map(|p| p[0] - p[1].max(p[2])).sum::<f64>() / arms.len() as f64;
            assert!(
                redness > 60.0,
                "frame {idx}: crack point of {} at ({cx}, {cy}): {redness:.0}",
                g["id"]
            );
        }
    }
    assert!(
        ore_px > 1000 && pile_px > 100,
        "outlines seen: ore {ore_px}, pile {pile_px} px"
    );
}

/// `oresight --version` names the version and the git commit it was built
/// from, and every result carries the same line, so a result can be traced
/// to the build that made it.
#[test]
fn the_version_names_the_commit_and_every_result_carries_it() {
    let out = oresight(&["--version"]);
    assert!(out.ok, "{}", out.stderr);
    let version = out.stdout.trim();
    // The commit git names here; built outside a checkout (a source
    // tarball), the binary says "unknown", and so must this.
    let commit = std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .current_dir(root())
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into());
    assert_eq!(
        version,
        format!("oresight {} (commit {commit})", env!("CARGO_PKG_VERSION"))
    );
    let run = replay_to_temp(&sim_recording());
    assert!(run.out.ok, "{}", run.out.stderr);
    for r in results(&run.results()) {
        assert_eq!(r["build"].as_str(), Some(version), "{r}");
    }
}
