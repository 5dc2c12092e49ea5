//! The live camera source against real GigE Vision peers: Aravis' fake
//! camera (`oresight simulate camera`), serving sim-frames/winze-a as a
//! Triton on 127.0.0.1 and a Helios2 on 127.0.0.2.
//!
//! Every test runs inside its own network namespace with loopback only:
//! Aravis discovery broadcasts on every interface, and the machine's network
//! must see none of it. The test re-runs itself under `unshare -r -n`, and
//! inside refuses to go on if any interface but `lo` exists.

mod common;

use common::netns::isolated;
use common::process::{wait_until, Proc, BIN};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant, SystemTime};

fn recording() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("sim-frames/winze-a")
}

/// A fake camera serving the recording, ready once it has said so.
fn fake(kind: &str, address: &str, extra: &[&str]) -> Proc {
    let rec = recording();
    let mut args = vec![
        "simulate",
        "camera",
        "--recording",
        rec.to_str().unwrap(),
        "--kind",
        kind,
        "--address",
        address,
    ];
    args.extend_from_slice(extra);
    let p = Proc::spawn(&args);
    assert!(
        p.wait_for_stderr(" on ", Duration::from_secs(20)),
        "fake {kind} did not start:\n{}",
        p.stderr()
    );
    p
}

fn fakes() -> (Proc, Proc) {
    (
        fake("triton", "127.0.0.1", &[]),
        fake("helios2", "127.0.0.2", &[]),
    )
}

/// A config for the two fake cameras at 10 fps, with quick loss detection.
/// `timestamps`: "host" pairs by arrival; "camera" by the cameras' clocks,
/// which for two fake cameras on one machine are one clock, as PTP makes
/// them on site.
fn camera_config(dir: &Path, timestamps: &str, publish: &str) -> PathBuf {
    let cal = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/calibration.toml");
    let text = format!(
        r#"calibration = "{}"
[source]
kind = "cameras"
[source.rgb]
camera = "127.0.0.1"
frame_rate_hz = 10.0
packet_size = 8192
[source.tof]
camera = "127.0.0.2"
frame_rate_hz = 10.0
packet_size = 8192
[source.link]
timestamps = "{timestamps}"
lost_after_ms = 1000
retry_min_ms = 100
retry_max_ms = 400
[publish]
stdout = false
{publish}
"#,
        cal.display()
    );
    let p = dir.join("oresight.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// How an image differs from the nearest of some images, for a failure
/// message: a torn frame, a black one and another pixel format read apart.
fn how_far(got: &[u8], among: &[Vec<u8>]) -> String {
    let zeros = got.iter().filter(|&&b| b == 0).count();
    let mut text = format!("{} bytes, {zeros} of them zero", got.len());
    for (k, want) in among.iter().enumerate() {
        let differ = |(a, b): (&u8, &u8)| a != b;
        let n = want.iter().zip(got).filter(|&p| differ(p)).count();
        let first = want.iter().zip(got).position(differ);
        let last = want.iter().zip(got).rposition(differ);
        text += &format!(
            "; frame {k} ({} bytes): {n} differ, from byte {first:?} to {last:?}",
            want.len()
        );
    }
    text
}

/// sim-frames/winze-a's true floor plane (truth/000000.toml), RGB frame.
const WINZE_A_FLOOR: &str = "[floor]\nmode = \"fixed\"\nnormal = [0.00782482639363352, -0.07197485301537754, -0.9973757529764418]\nd_m = 5.0\n";

fn png_bytes(path: &Path) -> Vec<u8> {
    image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .into_bytes()
}

/// Which served frame each recorded pair of `rec` holds, RGB and ToF:
/// every recorded frame must be one the fake cameras served, whole (a
/// panic names the one that is not, with `context`).
fn served_frames_of(rec: &Path, context: &str) -> Vec<(usize, usize)> {
    let src = recording();
    let n_src = std::fs::read_dir(src.join("rgb")).unwrap().count();
    let src_rgb: Vec<Vec<u8>> = (0..n_src)
        .map(|i| png_bytes(&src.join(format!("rgb/{i:06}.png"))))
        .collect();
    let src_tof: Vec<Vec<u8>> = (0..n_src)
        .map(|i| png_bytes(&src.join(format!("tof/{i:06}.png"))))
        .collect();
    let n = std::fs::read_dir(rec.join("rgb")).unwrap().count();
    (0..n)
        .map(|i| {
            let rgb = png_bytes(&rec.join(format!("rgb/{i:06}.png")));
            let tof = png_bytes(&rec.join(format!("tof/{i:06}.png")));
            let k = src_rgb.iter().position(|s| *s == rgb).unwrap_or_else(|| {
                panic!("recorded rgb {i} {}\n{context}", unmatched(&rgb, &src_rgb))
            });
            let kt = src_tof.iter().position(|s| *s == tof).unwrap_or_else(|| {
                panic!("recorded tof {i} {}\n{context}", unmatched(&tof, &src_tof))
            });
            (k, kt)
        })
        .collect()
}

/// Why a recorded frame is none of the served ones, for the failure
/// message: against the nearest served frame, how many bytes differ and
/// where, and how much of the recorded frame is zero (a black fill of the
/// fake's, or a buffer cut short).
fn unmatched(recorded: &[u8], served: &[Vec<u8>]) -> String {
    let zeros = recorded.iter().filter(|&&b| b == 0).count();
    let nearest = served
        .iter()
        .enumerate()
        .filter(|(_, s)| s.len() == recorded.len())
        .map(|(k, s)| {
            let diff: Vec<usize> = (0..s.len()).filter(|&j| s[j] != recorded[j]).collect();
            (k, diff)
        })
        .min_by_key(|(_, d)| d.len());
    let near = match nearest {
        Some((k, d)) => {
            let (first, last) = (
                d.first().copied().unwrap_or(0),
                d.last().copied().unwrap_or(0),
            );
            // Whose bytes the differing run holds: another served frame's
            // (two images sent under one frame id) or none (stale memory).
            let run = &recorded[first..=last];
            let from: Vec<usize> = served
                .iter()
                .enumerate()
                .filter(|(j, s)| *j != k && s.len() == recorded.len() && &s[first..=last] == run)
                .map(|(j, _)| j)
                .collect();
            format!(
                "nearest is served frame {k}: {} of {} bytes differ, from byte {first} to {last}; that run is served frame(s) {from:?}'s",
                d.len(),
                recorded.len(),
            )
        }
        None => format!("no served frame has its {} bytes", recorded.len()),
    };
    format!(
        "is none of the served frames ({near}; {:.1}% of its bytes are zero)",
        100.0 * zeros as f64 / recorded.len().max(1) as f64
    )
}

/// `served_frames_of`, and each pair holds the RGB and ToF frames the
/// fakes served together: the served frame index of each pair.
fn source_frames_of(rec: &Path, context: &str) -> Vec<usize> {
    let csv = std::fs::read_to_string(rec.join("frames.csv")).unwrap();
    served_frames_of(rec, context)
        .into_iter()
        .enumerate()
        .map(|(i, (k, kt))| {
            assert_eq!(
                k, kt,
                "pair {i}: RGB frame {k} paired with ToF frame {kt}; frames.csv:\n{csv}"
            );
            k
        })
        .collect()
}

fn results(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .filter(|l| l.ends_with('}'))
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

#[test]
fn discovery_lists_both_fakes_and_features_come_from_the_helios2() {
    isolated(
        "discovery_lists_both_fakes_and_features_come_from_the_helios2",
        || {
            let _f = fakes();
            let out = Command::new(BIN).arg("cameras").output().unwrap();
            let list = String::from_utf8_lossy(&out.stdout);
            assert!(out.status.success());
            for want in [
                "TRI032S-CC",
                "SIM-RGB-1",
                "127.0.0.1",
                "HTP003S-001",
                "SIM-TOF-1",
                "127.0.0.2",
                "GigEVision",
            ] {
                assert!(list.contains(want), "{want} missing from:\n{list}");
            }
            let out = Command::new(BIN)
                .args(["cameras", "--features", "127.0.0.2"])
                .output()
                .unwrap();
            let f = String::from_utf8_lossy(&out.stdout);
            let value = |k: &str| {
                f.lines()
                    .find(|l| l.split_whitespace().next() == Some(k))
                    .and_then(|l| l.split_whitespace().nth(1))
                    .unwrap_or_else(|| panic!("{k} missing from:\n{f}"))
                    .to_string()
            };
            assert_eq!(value("DeviceModelName"), "HTP003S-001");
            assert_eq!(value("PixelFormat"), "Coord3D_ABCY16");
            assert_eq!(value("Scan3dCoordinateScale[CoordinateC]"), "0.25");
            assert_eq!(value("Scan3dCoordinateOffset[CoordinateA]"), "-8192");
            // Opening by an address nobody answers names it and ends.
            let t = Instant::now();
            let out = Command::new(BIN)
                .args(["cameras", "--features", "127.0.0.9"])
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(
                !out.status.success() && err.contains("127.0.0.9") && err.contains("not found"),
                "{err}"
            );
            assert!(t.elapsed() < Duration::from_secs(15));
        },
    );
}

#[test]
fn record_then_replay_is_byte_exact() {
    isolated("record_then_replay_is_byte_exact", || {
        let _f = fakes();
        let dir = tempfile::tempdir().unwrap();
        let cfg = camera_config(dir.path(), "host", "");
        let rec = dir.path().join("rec");
        let out = Command::new(BIN)
            .args([
                "record",
                "--out",
                rec.to_str().unwrap(),
                "--frames",
                "4",
                "--config",
                cfg.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{err}");
        assert!(err.contains("recorded 4 pairs"), "{err}");
        // Every recorded pair is one of the recording's own pairs, bit for bit.
        // A torn frame's message carries the recorder's stream counters.
        let from = source_frames_of(&rec, &err);
        assert_eq!(from.len(), 4);
        let meta = std::fs::read_to_string(rec.join("recording.toml")).unwrap();
        for want in [
            "model = \"TRI032S-CC\"",
            "serial = \"SIM-RGB-1\"",
            "pixel_format = \"BayerRG8\"",
            "scale_mm = [0.25, 0.25, 0.25]",
            "frame_rate_hz = 10.0",
            "timestamps = \"host\"",
        ] {
            assert!(
                meta.contains(want),
                "{want} missing from recording.toml:\n{meta}"
            );
        }
        // Replay reads it back as the pipeline's input.
        let res = dir.path().join("r.jsonl");
        let out = Command::new(BIN)
            .args([
                "replay",
                rec.to_str().unwrap(),
                "--results-out",
                res.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(results(&res).len(), 4);
        // RGB8 from the same Triton: what the host would have demosaiced.
        let text = std::fs::read_to_string(&cfg)
            .unwrap()
            .replace("[source.rgb]\n", "[source.rgb]\npixel_format = \"RGB8\"\n");
        std::fs::write(&cfg, text).unwrap();
        let rec8 = dir.path().join("rec8");
        let out = Command::new(BIN)
            .args([
                "record",
                "--out",
                rec8.to_str().unwrap(),
                "--frames",
                "2",
                "--config",
                cfg.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let meta =
            oresight::recording::read_meta(&oresight::recording::Layout::new(recording())).unwrap();
        let served: Vec<Vec<u8>> = (0..3)
            .map(|i| {
                oresight::recording::read_rgb_png(
                    &recording().join(format!("rgb/{i:06}.png")),
                    &meta.rgb,
                )
                .unwrap()
                .into_raw()
            })
            .collect();
        for i in 0..2 {
            let got = image::open(rec8.join(format!("rgb/{i:06}.png"))).unwrap();
            assert!(
                matches!(got, image::DynamicImage::ImageRgb8(_)),
                "an RGB8 recording holds 3-channel PNGs"
            );
            let got = got.into_bytes();
            assert!(
                served.contains(&got),
                "RGB8 frame {i} is none of the served frames: {}",
                how_far(&got, &served)
            );
        }
    });
}

#[test]
fn the_daemon_publishes_what_replay_computes_from_the_frames_served() {
    isolated(
        "the_daemon_publishes_what_replay_computes_from_the_frames_served",
        || {
            let _f = fakes();
            let dir = tempfile::tempdir().unwrap();
            let live = dir.path().join("live.jsonl");
            let rec = dir.path().join("processed");
            // Under the analysis' load, arrival times jitter by more than a
            // frame period on two cores; the cameras' clocks do not.
            let cfg = camera_config(
                dir.path(),
                "camera",
                // The floor fixed (winze-a's true plane): the automatic fit is
                // seeded by the pair's sequence number, which counts the pairs
                // dropped live and not those of the replay.
                &format!(
                    "results_file = \"{}\"\nrecording = \"{}\"\n{WINZE_A_FLOOR}",
                    live.display(),
                    rec.display()
                ),
            );
            let d = Proc::spawn(&["run", "--config", cfg.to_str().unwrap()]);
            assert!(
                wait_until(Duration::from_secs(60), || results(&live).len() >= 4),
                "no results:\n{}",
                d.stderr()
            );
            let (status, took, err) = d.terminate();
            assert!(status.success(), "{err}");
            assert!(took < Duration::from_secs(3), "SIGTERM took {took:?}");
            let live = results(&live);
            // The frames the daemon processed are the fake cameras' frames.
            let from = source_frames_of(&rec, &err);
            assert_eq!(from.len(), live.len(), "one recorded pair per result");
            // Replaying exactly those frames gives exactly those results.
            let again = dir.path().join("again.jsonl");
            let out = Command::new(BIN)
                .args([
                    "replay",
                    rec.to_str().unwrap(),
                    "--results-out",
                    again.to_str().unwrap(),
                    "--config",
                    cfg.to_str().unwrap(),
                ])
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            let again = results(&again);
            assert_eq!(again.len(), live.len());
            for (a, b) in live.iter().zip(&again) {
                assert!(
                    !a["regions"].as_array().unwrap().is_empty(),
                    "a winze-a frame has rocks"
                );
                assert_eq!(a["regions"], b["regions"]);
                assert_eq!(a["floor"], b["floor"]);
                assert_eq!(a["rgb_ts_ns"], b["rgb_ts_ns"]);
            }
        },
    );
}

#[test]
fn a_camera_killed_mid_stream_is_recovered_with_its_settings_written_again() {
    isolated(
        "a_camera_killed_mid_stream_is_recovered_with_its_settings_written_again",
        || {
            let (_rgb, tof) = fakes();
            let dir = tempfile::tempdir().unwrap();
            let live = dir.path().join("live.jsonl");
            let cfg = camera_config(
                dir.path(),
                "host",
                &format!("results_file = \"{}\"\n[publish.http]", live.display()),
            );
            let d = Proc::spawn(&["run", "--config", cfg.to_str().unwrap()]);
            assert!(
                wait_until(Duration::from_secs(60), || results(&live).len() >= 2),
                "no results:\n{}",
                d.stderr()
            );
            assert_eq!(common::http("GET", "/healthz").0, 200);
            // Power cut: no goodbye from the camera.
            tof.signal("KILL");
            let tof_pid = tof.child.id();
            drop(tof);
            let killed = now_ns();
            // A killed fake camera runs no clean-up: nothing of it may be
            // left in the temporary directory.
            let left: Vec<String> = std::fs::read_dir(std::env::temp_dir())
                .unwrap()
                .filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with("oresight-fake-") && n.contains(&format!("-{tof_pid}.")))
                .collect();
            assert!(left.is_empty(), "the killed fake camera left {left:?}");
            assert!(
                d.wait_for_stderr("tof camera 127.0.0.2: lost", Duration::from_secs(10)),
                "{}",
                d.stderr()
            );
            // The operators see it: health and the camera counters.
            let (code, _, body) = common::http("GET", "/healthz");
            let why = String::from_utf8_lossy(&body).to_string();
            assert_eq!(code, 503, "{why}");
            assert!(why.contains("tof camera is not streaming"), "{why}");
            let metric = |name: &str, camera: &str| -> f64 {
                let text = String::from_utf8(common::http("GET", "/metrics").2).unwrap();
                let key = format!("{name}{{camera=\"{camera}\"}} ");
                text.lines()
                    .find_map(|l| l.strip_prefix(&key))
                    .unwrap_or_else(|| panic!("no {key} in\n{text}"))
                    .parse()
                    .unwrap()
            };
            assert!(metric("oresight_camera_frames_total", "rgb") > 0.0);
            assert!(metric("oresight_camera_losses_total", "tof") >= 1.0);
            assert_eq!(metric("oresight_camera_streaming", "tof"), 0.0);
            std::thread::sleep(Duration::from_millis(1500));
            let tof = fake("helios2", "127.0.0.2", &[]);
            let back = now_ns();
            assert!(
                wait_until(Duration::from_secs(30), || results(&live).iter().any(|r| r
                    ["tof_ts_ns"]
                    .as_u64()
                    .unwrap()
                    > back)),
                "no result after the camera returned:\n{}",
                d.stderr()
            );
            assert!(
                metric("oresight_camera_connects_total", "tof") >= 2.0,
                "reconnected"
            );
            let (status, _, err) = d.terminate();
            assert!(status.success(), "{err}");
            // Nothing was published from the interval without a ToF camera.
            for r in results(&live) {
                let t = r["tof_ts_ns"].as_u64().unwrap();
                assert!(
                    !(killed < t && t < back),
                    "a result stamped inside the outage: {t}"
                );
            }
            // At least the kill; a loaded machine may add a stall of its own.
            let losses: u32 = err
                .split("cameras lost ")
                .nth(1)
                .and_then(|t| t.split(' ').next())
                .and_then(|n| n.parse().ok())
                .unwrap_or_else(|| panic!("no loss count in\n{err}"));
            assert!(losses >= 1, "{err}");
            // The restarted camera came up at its defaults (30 fps, 1400-byte
            // packets); the daemon set it to the configured 10 fps and 8192.
            let (_, _, tof_err) = tof.terminate();
            assert!(
                tof_err.contains("AcquisitionFrameRate 10.00, GevSCPSPacketSize 8192"),
                "{tof_err}"
            );
        },
    );
}

#[test]
fn packet_loss_is_counted_and_streaming_goes_on() {
    isolated("packet_loss_is_counted_and_streaming_goes_on", || {
        let _rgb = fake("triton", "127.0.0.1", &["--lost-ratio", "0.002"]);
        let _tof = fake("helios2", "127.0.0.2", &[]);
        let dir = tempfile::tempdir().unwrap();
        let cfg = camera_config(dir.path(), "host", "");
        let rec = dir.path().join("rec");
        let out = Command::new(BIN)
            .args([
                "record",
                "--out",
                rec.to_str().unwrap(),
                "--seconds",
                "3",
                "--config",
                cfg.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{err}");
        let line = err
            .lines()
            .find(|l| l.starts_with("recorded "))
            .unwrap_or_else(|| panic!("{err}"));
        let num = |after: &str| -> u64 {
            let rgb = &line[line.find("rgb:").unwrap()..line.find("tof:").unwrap()];
            let i = rgb
                .find(after)
                .unwrap_or_else(|| panic!("{after} in {rgb}"));
            rgb[..i].split_whitespace().last().unwrap().parse().unwrap()
        };
        let pairs: u64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
        assert!(pairs >= 1, "{line}");
        assert!(
            num(" incomplete") + num(" missing packets") > 0,
            "0.2% packet loss went uncounted: {line}"
        );
        // What was recorded is whole: damaged frames were not passed on.
        // (Not which partner each got: pairing by host arrival time, a frame
        // that waited for resent packets can arrive beside the other
        // camera's next frame. PTP timestamps pair it right; the pairing
        // itself is tested without loss.)
        assert!(!served_frames_of(&rec, line).is_empty());
    });
}

#[test]
fn an_absent_camera_is_retried_and_sigterm_is_answered_meanwhile() {
    isolated(
        "an_absent_camera_is_retried_and_sigterm_is_answered_meanwhile",
        || {
            let dir = tempfile::tempdir().unwrap();
            let live = dir.path().join("live.jsonl");
            let cfg = camera_config(
                dir.path(),
                "host",
                &format!("results_file = \"{}\"", live.display()),
            );
            // Nobody there: retried, reported, and SIGTERM still ends it.
            let d = Proc::spawn(&["run", "--config", cfg.to_str().unwrap()]);
            assert!(
                wait_until(Duration::from_secs(20), || d
                    .stderr()
                    .matches("retrying in")
                    .count()
                    >= 4),
                "{}",
                d.stderr()
            );
            let (status, took, err) = d.terminate();
            assert!(status.success(), "{err}");
            assert!(
                took < Duration::from_secs(4),
                "SIGTERM with the cameras absent took {took:?}"
            );
            assert!(
                err.contains("127.0.0.1: not found") && err.contains("127.0.0.2: not found"),
                "{err}"
            );
            // Absent at start, then plugged in: streamed without a restart.
            let d = Proc::spawn(&["run", "--config", cfg.to_str().unwrap()]);
            assert!(d.wait_for_stderr("retrying in", Duration::from_secs(20)));
            let _f = fakes();
            assert!(
                wait_until(Duration::from_secs(60), || !results(&live).is_empty()),
                "{}",
                d.stderr()
            );
            let (status, _, err) = d.terminate();
            assert!(status.success(), "{err}");
        },
    );
}

#[test]
fn a_camera_that_is_not_the_configured_model_is_refused_by_name() {
    isolated(
        "a_camera_that_is_not_the_configured_model_is_refused_by_name",
        || {
            let _f = fakes();
            let dir = tempfile::tempdir().unwrap();
            let live = dir.path().join("live.jsonl");
            let cfg = camera_config(
                dir.path(),
                "host",
                &format!("results_file = \"{}\"", live.display()),
            );
            // The ToF address given as the RGB camera: a Helios2 is no Triton.
            let text = std::fs::read_to_string(&cfg).unwrap().replacen(
                "camera = \"127.0.0.1\"",
                "camera = \"127.0.0.2\"",
                1,
            );
            std::fs::write(&cfg, text).unwrap();
            let d = Proc::spawn(&["run", "--config", cfg.to_str().unwrap()]);
            let want = "rgb camera 127.0.0.2: DeviceModelName: the camera reports HTP003S-001, expected a model starting with \\\"TRI\\\"";
            assert!(
                d.wait_for_stderr(want, Duration::from_secs(20)),
                "{}",
                d.stderr()
            );
            let (status, _, err) = d.terminate();
            assert!(status.success(), "{err}");
            assert!(
                results(&live).is_empty(),
                "nothing published without a Triton"
            );
        },
    );
}
