//! The simulator writes the same bytes for the same seeds.

mod common;

use common::*;
use std::path::Path;

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for sub in ["", "rgb", "tof", "truth"] {
        let d = dir.join(sub);
        let mut names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_file())
            .collect();
        names.sort();
        for p in names {
            out.push((
                p.strip_prefix(dir).unwrap().display().to_string(),
                std::fs::read(&p).unwrap(),
            ));
        }
    }
    out
}

/// One frame of `oresight simulate scene` into `out` with these seeds.
fn simulate_one(out: &Path, seed: &str, rig_seed: &str, extra: &[&str]) {
    let mut args = vec![
        "simulate",
        "scene",
        "--out",
        out.to_str().unwrap(),
        "--frames",
        "1",
        "--seed",
        seed,
        "--rig-seed",
        rig_seed,
    ];
    args.extend_from_slice(extra);
    let o = oresight(&args);
    assert!(o.ok, "{}", o.stderr);
}

#[test]
fn same_seed_same_bytes_and_other_seed_other_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |name: &str, seed: &str| {
        let out_dir = tmp.path().join(name);
        simulate_one(&out_dir, seed, "4", &["--dust", "light"]);
        files(&out_dir)
    };
    let a = run("a", "9");
    let b = run("b", "9");
    assert!(
        a.len() >= 7,
        "recording.toml, frames.csv, rgb, tof, truth png+toml, calibration: {:?}",
        a.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for (fa, fb) in a.iter().zip(&b) {
        assert_eq!(fa.0, fb.0);
        assert!(
            fa.1 == fb.1,
            "{} differs between two runs with the same seed",
            fa.0
        );
    }
    let c = run("c", "10");
    let rgb = |v: &Vec<(String, Vec<u8>)>| {
        v.iter()
            .find(|f| f.0 == "rgb/000000.png")
            .unwrap()
            .1
            .clone()
    };
    assert_ne!(rgb(&a), rgb(&c), "another seed makes another scene");
}

#[test]
fn calibration_recording_has_board_and_poses() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("cal");
    let o = oresight(&[
        "simulate",
        "calibration",
        "--out",
        dir.to_str().unwrap(),
        "--views",
        "2",
        "--seed",
        "3",
        "--board",
        "acircles",
    ]);
    assert!(o.ok, "{}", o.stderr);
    let layout = oresight::recording::Layout::new(&dir);
    let meta = oresight::recording::read_meta(&layout).unwrap();
    let board = meta.board.expect("[board] section");
    assert_eq!(
        (board.kind.as_str(), board.cols, board.rows),
        ("acircles", 4, 11)
    );
    for i in 0..2 {
        let t = oresight::recording::read_truth(&layout, i).unwrap();
        let pose = t.board_pose.expect("board pose per view");
        let dist = (pose.t_mm.iter().map(|v| v * v).sum::<f64>()).sqrt();
        assert!((1400.0..5300.0).contains(&dist), "board {dist} mm away");
    }
    oresight::calib::load_calibration(&layout.truth_calibration()).unwrap();
}

/// The committed recording is exactly what its make.sh produces (frame 0,
/// to keep the test short): the repository's data has a source.
#[test]
fn committed_sim_frames_match_the_simulator() {
    let tmp = tempfile::tempdir().unwrap();
    let out_dir = tmp.path().join("again");
    simulate_one(
        &out_dir,
        "1",
        "1",
        &[
            "--pixel-format",
            "BayerRG8",
            "--tof-lens",
            "pinhole",
            "--rgb-k3",
            "zero",
        ],
    );
    for f in [
        "rgb/000000.png",
        "tof/000000.png",
        "truth/000000.png",
        "truth/000000.toml",
        "truth/calibration.toml",
    ] {
        let committed = std::fs::read(sim_recording().join(f)).unwrap();
        let fresh = std::fs::read(out_dir.join(f)).unwrap();
        assert!(
            committed == fresh,
            "sim-frames/winze-a/{f} is not what sim-frames/make.sh makes: regenerate it"
        );
    }
}
