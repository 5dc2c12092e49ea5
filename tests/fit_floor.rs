//! `oresight fit-floor` on a simulated empty winze: the plane against the
//! recording's true floor, from the whole cloud and from marked points, and
//! the written `[floor]` section loading as a config.

mod common;

use common::{oresight, root};
use std::path::{Path, PathBuf};

fn config_with(dir: &Path, calibration: &Path, floor: &str) -> PathBuf {
    // Callers pass a whole `[floor]` section (as fit-floor writes it).
    common::config_with_floor(dir, Some(calibration), &floor.replacen("[floor]\n", "", 1))
}

fn truth_floor(rec: &Path) -> ([f64; 3], f64) {
    let t: toml::Value =
        toml::from_str(&std::fs::read_to_string(rec.join("truth/000000.toml")).unwrap()).unwrap();
    let f = &t["floor"];
    let n: Vec<f64> = f["normal"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_float().unwrap())
        .collect();
    ([n[0], n[1], n[2]], f["d_m"].as_float().unwrap())
}

fn written_floor(path: &Path) -> ([f64; 3], f64) {
    let t: toml::Value = toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let f = &t["floor"];
    assert_eq!(f["mode"].as_str(), Some("fixed"));
    let n: Vec<f64> = f["normal"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_float().unwrap())
        .collect();
    ([n[0], n[1], n[2]], f["d_m"].as_float().unwrap())
}

fn angle_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    let dot: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
    dot.clamp(-1.0, 1.0).acos().to_degrees()
}

#[test]
fn fit_floor_recovers_the_empty_winze_floor() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("empty");
    let o = oresight(&[
        "simulate",
        "scene",
        "--out",
        rec.to_str().unwrap(),
        "--frames",
        "2",
        "--ore",
        "0",
        "--piles",
        "0",
        "--seed",
        "4",
    ]);
    assert!(o.ok, "{}", o.stderr);
    let truth_cal = rec.join("truth/calibration.toml");
    let (tn, td) = truth_floor(&rec);

    // The whole cloud, RANSAC per frame, pooled.
    let cfg = config_with(dir.path(), &truth_cal, "[floor]\nmode = \"auto\"\n");
    let out = dir.path().join("floor.toml");
    let o = oresight(&[
        "fit-floor",
        rec.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--config",
        cfg.to_str().unwrap(),
    ]);
    assert!(o.ok, "{}", o.stderr);
    assert!(o.stdout.contains("RMS"), "{}", o.stdout);
    let (n, d) = written_floor(&out);
    assert!(angle_deg(n, tn) < 0.2, "normal {n:?} against {tn:?}");
    assert!((d - td).abs() < 0.005, "d {d} against {td}");

    // The written section is a valid [floor] for the daemon.
    let section = std::fs::read_to_string(&out).unwrap();
    let fixed = config_with(dir.path(), &truth_cal, &section);
    let o = oresight(&["check-config", fixed.to_str().unwrap()]);
    assert!(
        o.ok && o.stdout.contains("mode = \"fixed\""),
        "{}{}",
        o.stdout,
        o.stderr
    );

    // Nine marks across the ToF image, as the paper labels the floor.
    let marks: Vec<String> = [120, 320, 520]
        .iter()
        .flat_map(|&u| [90, 240, 390].map(move |v| format!("[{u}, {v}]")))
        .collect();
    let cfg = config_with(
        dir.path(),
        &truth_cal,
        &format!(
            "[floor]\nmode = \"points\"\nmarks_px = [{}]\n",
            marks.join(", ")
        ),
    );
    let out2 = dir.path().join("floor-marks.toml");
    let o = oresight(&[
        "fit-floor",
        rec.to_str().unwrap(),
        "--out",
        out2.to_str().unwrap(),
        "--config",
        cfg.to_str().unwrap(),
    ]);
    assert!(o.ok, "{}", o.stderr);
    let (n2, d2) = written_floor(&out2);
    assert!(
        angle_deg(n2, tn) < 0.5,
        "marks: normal {n2:?} against {tn:?}"
    );
    assert!((d2 - td).abs() < 0.01, "marks: d {d2} against {td}");

    // A fixed plane is not something to fit.
    let o = oresight(&[
        "fit-floor",
        rec.to_str().unwrap(),
        "--out",
        out2.to_str().unwrap(),
        "--config",
        fixed.to_str().unwrap(),
    ]);
    assert!(!o.ok && o.stderr.contains("--floor auto"), "{}", o.stderr);
}

#[test]
fn marks_given_in_3d_fit_exactly_and_too_few_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let cal = root().join("config/calibration.toml");
    // Three points of the plane z = 5 (normal towards the camera: -z).
    let cfg = config_with(
        dir.path(),
        &cal,
        "[floor]\nmode = \"points\"\nmarks_m = [[0.0, 0.0, 5.0], [1.0, 0.0, 5.0], [0.0, 1.0, 5.0]]\n",
    );
    let o = oresight(&[
        "fit-floor",
        common::sim_recording().to_str().unwrap(),
        "--out",
        dir.path().join("f.toml").to_str().unwrap(),
        "--config",
        cfg.to_str().unwrap(),
    ]);
    assert!(o.ok, "{}", o.stderr);
    let (n, d) = written_floor(&dir.path().join("f.toml"));
    assert!(
        angle_deg(n, [0.0, 0.0, -1.0]) < 1e-6 && (d - 5.0).abs() < 1e-9,
        "{n:?} {d}"
    );
    let bad = config_with(
        dir.path(),
        &cal,
        "[floor]\nmode = \"points\"\nmarks_m = [[0.0, 0.0, 5.0]]\n",
    );
    let o = oresight(&["check-config", bad.to_str().unwrap()]);
    assert!(
        !o.ok && o.stderr.contains("floor.marks_px") && o.stderr.contains("at least 3"),
        "{}",
        o.stderr
    );
}
