//! Bad input and hostile conditions through the real binary: each gets an
//! error naming the file, key or flag, and none a panic, a hang or a silent
//! wrong answer.

mod common;

use common::*;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The default config with `floor` replaced.
fn config_with_floor(dir: &std::path::Path, floor: &str) -> std::path::PathBuf {
    let cal = root().join("config/calibration.toml");
    let p = dir.join("oresight.toml");
    std::fs::write(
        &p,
        format!(
            "calibration = {:?}\n[source]\nkind = \"replay\"\nreplay = {:?}\n[floor]\n{floor}\n",
            cal.to_str().unwrap(),
            sim_recording().to_str().unwrap()
        ),
    )
    .unwrap();
    p
}

#[test]
fn segment_flags_keep_to_the_config_ranges() {
    // Before: --hs 1e9 panicked ("capacity overflow"), 20000 took 19 GB.
    for (flag, value) in [
        ("--hs", "1e9"),
        ("--hs", "20000"),
        ("--hr", "1000"),
        ("--hs", "NaN"),
    ] {
        let t = Instant::now();
        let out = oresight(&[
            "segment",
            "sim-frames/winze-a/rgb/000000.png",
            flag,
            value,
            "--labels-out",
            "/dev/null",
        ]);
        assert!(!out.ok);
        let key = if flag == "--hs" {
            "`segment.hs`"
        } else {
            "`segment.hr`"
        };
        assert!(
            out.stderr.contains(key) && out.stderr.contains("allowed range"),
            "{flag} {value}: {}",
            out.stderr
        );
        assert!(!out.stderr.contains("panicked"), "{}", out.stderr);
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "refused before any work"
        );
    }
}

#[test]
fn scene_looks_out_of_range_are_refused_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    for (flag, value) in [
        ("--wet", "1.5"),
        ("--wet", "NaN"),
        ("--lamps", "0"),
        ("--lamps", "5"),
        ("--boulders", "1.5"),
        ("--stacked", "1.5"),
        ("--stacked", "NaN"),
    ] {
        let out = oresight(&[
            "simulate",
            "scene",
            "--out",
            dir.path().join("rec").to_str().unwrap(),
            flag,
            value,
        ]);
        assert!(!out.ok, "{flag} {value} was taken");
        assert!(out.stderr.contains(flag), "{flag} {value}: {}", out.stderr);
        assert!(
            !dir.path().join("rec").exists(),
            "{flag} {value}: a recording was begun"
        );
    }
}

#[test]
fn a_nan_or_non_unit_floor_normal_is_refused_by_key() {
    // Before: normal = [nan, 0, 1] passed and the daemon published no rocks.
    let dir = tempfile::tempdir().unwrap();
    for normal in ["[nan, 0.0, 1.0]", "[0.0, 0.0, 2.0]", "[inf, 0.0, 1.0]"] {
        let cfg = config_with_floor(
            dir.path(),
            &format!("mode = \"fixed\"\nnormal = {normal}\nd_m = 5.0"),
        );
        let out = oresight(&["check-config", cfg.to_str().unwrap()]);
        assert!(!out.ok, "{normal} accepted");
        assert!(
            out.stderr.contains("`floor.normal`") && out.stderr.contains("unit vector"),
            "{normal}: {}",
            out.stderr
        );
    }
    // Also when the mode does not use it: a NaN is never a valid value.
    let cfg = config_with_floor(dir.path(), "mode = \"auto\"\nd_m = nan");
    let out = oresight(&["check-config", cfg.to_str().unwrap()]);
    assert!(
        !out.ok && out.stderr.contains("`floor.d_m`"),
        "{}",
        out.stderr
    );
}

#[test]
fn config_files_that_are_devices_or_huge_are_refused_at_once() {
    // Before: /dev/zero read 8 GB in 3 s; /dev/urandom hung.
    for dev in ["/dev/zero", "/dev/urandom"] {
        let t = Instant::now();
        let out = oresight(&["check-config", dev]);
        assert!(!out.ok);
        assert!(
            out.stderr.contains(dev) && out.stderr.contains("not a regular file"),
            "{}",
            out.stderr
        );
        assert!(t.elapsed() < Duration::from_secs(10));
    }
    let dir = tempfile::tempdir().unwrap();
    let big = dir.path().join("big.toml");
    std::fs::write(&big, vec![b'#'; 3 << 20]).unwrap();
    let out = oresight(&["check-config", big.to_str().unwrap()]);
    assert!(
        !out.ok && out.stderr.contains("at most 1048576 bytes"),
        "{}",
        out.stderr
    );
}

#[test]
fn an_os_error_is_printed_once() {
    let out = oresight(&["check-config", "/nonexistent/oresight.toml"]);
    assert!(!out.ok);
    assert_eq!(
        out.stderr.matches("No such file or directory").count(),
        1,
        "{}",
        out.stderr
    );
}

#[test]
fn a_closed_output_pipe_ends_a_tool_quietly() {
    // Before: `evaluate ... | head -1` panicked with "Broken pipe", exit 101.
    let mut child = Command::new(env!("CARGO_BIN_EXE_oresight"))
        .args(["check-config", "config/oresight.toml"])
        .current_dir(root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // the reader goes away before a line is read
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_ne!(out.status.code(), Some(101), "{err}");
}

#[test]
fn sighup_does_not_stop_the_daemon() {
    // Before: SIGHUP ended `run` with exit 0 and no log line.
    let mut child = Command::new(env!("CARGO_BIN_EXE_oresight"))
        .args([
            "replay",
            "sim-frames/winze-a",
            "--realtime",
            "--loop",
            "--results-out",
            "/dev/null",
        ])
        .current_dir(root())
        .env("ORESIGHT_LOG", "warn")
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(800));
    let pid = child.id().to_string();
    let signal = |sig: &str| {
        Command::new("kill")
            .args(["-s", sig, &pid])
            .status()
            .unwrap();
    };
    signal("HUP");
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        child.try_wait().unwrap().is_none(),
        "SIGHUP ended the process"
    );
    signal("TERM");
    let t = Instant::now();
    while child.try_wait().unwrap().is_none() {
        assert!(
            t.elapsed() < Duration::from_secs(10),
            "no exit after SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("SIGHUP") && err.contains("ignored"),
        "SIGHUP is logged: {err}"
    );
}

#[test]
fn a_loop_over_an_unreadable_recording_stops_with_an_error() {
    // Before: 100% CPU forever (493,183 warnings in 5 s).
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("bad");
    copy_dir(&sim_recording(), &rec);
    for i in 0..3 {
        std::fs::write(rec.join(format!("rgb/{i:06}.png")), b"not a png").unwrap();
    }
    let t = Instant::now();
    let out = oresight(&[
        "replay",
        rec.to_str().unwrap(),
        "--loop",
        "--results-out",
        "/dev/null",
    ]);
    assert!(!out.ok, "{}", out.stderr);
    assert!(
        out.stderr.contains("none of the 3 frames could be read"),
        "{}",
        out.stderr
    );
    assert!(
        out.stderr.contains("no frame could be processed"),
        "{}",
        out.stderr
    );
    assert!(t.elapsed() < Duration::from_secs(30));
}

#[test]
fn a_board_without_spacing_takes_the_recordings_or_is_refused_and_a_huge_board_is_refused() {
    // Before: circles:7x5 meant 1 mm (504 mm translation error, exit 0);
    // circles:100000x100000 overflowed u32 and took 24 GB.
    let dir = tempfile::tempdir().unwrap();
    let out_file = dir.path().join("cal.toml");
    let out = oresight(&[
        "calibrate",
        "sim-frames/winze-a",
        "--board",
        "circles:7x5",
        "--out",
        out_file.to_str().unwrap(),
    ]);
    assert!(
        !out.ok && out.stderr.contains("needs the spacing"),
        "{}",
        out.stderr
    );
    let t = Instant::now();
    let out = oresight(&[
        "calibrate",
        "sim-frames/winze-a",
        "--board",
        "circles:100000x100000:60",
        "--out",
        out_file.to_str().unwrap(),
    ]);
    assert!(
        !out.ok && out.stderr.contains("too large"),
        "{}",
        out.stderr
    );
    assert!(t.elapsed() < Duration::from_secs(10));
    // A calibration recording's own spacing is used when the flag has none.
    let rec = dir.path().join("cal");
    let sim = oresight(&[
        "simulate",
        "calibration",
        "--out",
        rec.to_str().unwrap(),
        "--views",
        "3",
        "--seed",
        "5",
    ]);
    assert!(sim.ok, "{}", sim.stderr);
    let t_mm = |board: Option<&str>| {
        let f = dir.path().join("c.toml");
        let mut args = vec![
            "calibrate",
            rec.to_str().unwrap(),
            "--out",
            f.to_str().unwrap(),
        ];
        if let Some(b) = board {
            args.extend_from_slice(&["--board", b]);
        }
        let out = oresight(&args);
        assert!(out.ok, "{}", out.stderr);
        let cal = oresight::calib::load_calibration(&f).unwrap();
        cal.tof_to_rgb.translation.vector
    };
    let (own, flag) = (t_mm(None), t_mm(Some("circles:7x5")));
    assert!((own - flag).norm() < 1e-9, "{own} vs {flag}");
    assert!(own.norm() > 0.02, "a real translation: {own}");
}

#[test]
fn realtime_results_reach_the_file_frame_by_frame_and_a_long_gap_is_interruptible() {
    // Before: with frame 1 stamped long after frame 0, SIGTERM was ignored
    // during the wait and --results-out stayed empty (flushed at the end).
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("gap");
    copy_dir(&sim_recording(), &rec);
    std::fs::write(rec.join("frames.csv"), "index,rgb_ts_ns,tof_ts_ns\n0,0,0\n1,100000000000000000,100000000000000000\n2,100000000100000000,100000000100000000\n").unwrap();
    let res = dir.path().join("r.jsonl");
    let mut child = Command::new(env!("CARGO_BIN_EXE_oresight"))
        .args([
            "replay",
            rec.to_str().unwrap(),
            "--realtime",
            "--results-out",
            res.to_str().unwrap(),
        ])
        .current_dir(root())
        .env("ORESIGHT_LOG", "warn")
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t = Instant::now();
    let lines = || {
        std::fs::read_to_string(&res)
            .unwrap_or_default()
            .lines()
            .count()
    };
    while lines() < 1 {
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "frame 0's result never reached the file"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        child.try_wait().unwrap().is_none(),
        "still waiting for frame 1"
    );
    Command::new("kill")
        .args(["-s", "TERM", &child.id().to_string()])
        .status()
        .unwrap();
    let t = Instant::now();
    while child.try_wait().unwrap().is_none() {
        assert!(
            t.elapsed() < Duration::from_secs(5),
            "SIGTERM ignored during the wait"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let text = std::fs::read_to_string(&res).unwrap();
    assert_eq!(text.lines().count(), 1);
    assert!(text.ends_with("}\n"), "a complete last line");
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("waiting 10 s instead"),
        "the gap is capped with a warning"
    );
}

#[test]
fn a_frame_listed_twice_is_refused_and_odd_timestamps_are_warned_of() {
    // Before: one view four times calibrated ("4 of 4 views", 266 mm error),
    // and a duplicated scene index processed frame 0 twice.
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("dup");
    copy_dir(&sim_recording(), &rec);
    std::fs::write(
        rec.join("frames.csv"),
        "index,rgb_ts_ns,tof_ts_ns\n0,0,0\n0,100,100\n2,200,200\n",
    )
    .unwrap();
    let out = oresight(&[
        "replay",
        rec.to_str().unwrap(),
        "--results-out",
        "/dev/null",
    ]);
    assert!(
        !out.ok
            && out.stderr.contains("frames.csv")
            && out.stderr.contains("frame index 0 is listed twice"),
        "{}",
        out.stderr
    );
    std::fs::write(
        rec.join("frames.csv"),
        "index,rgb_ts_ns,tof_ts_ns\n0,500000000,0\n1,400000000,400000000\n2,600000000,600000000\n",
    )
    .unwrap();
    let out = oresight(&[
        "replay",
        rec.to_str().unwrap(),
        "--results-out",
        "/dev/null",
    ]);
    assert!(out.ok, "{}", out.stderr);
    assert!(
        out.stderr.contains("frame 1 is not stamped after frame 0"),
        "{}",
        out.stderr
    );
    assert!(
        out.stderr
            .contains("frame 0's RGB and ToF stamps are 500 ms apart"),
        "{}",
        out.stderr
    );
}

#[test]
fn arrays_of_the_wrong_shape_are_refused_naming_the_field() {
    // Before: a 3x4 K, an 8-coefficient dist, a 4-element t_mm, a 3-element
    // image_size and a 4-element floor.normal all loaded, truncated.
    let dir = tempfile::tempdir().unwrap();
    let good = "K = [[1740.0, 0.0, 1024.0], [0.0, 1740.0, 768.0], [0.0, 0.0, 1.0]]\ndist = [-0.12, 0.05, 0.0002, -0.0001, 0.0]\nR = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\nt_mm = [0.0, 65.0, 0.0]\n";
    let check = |cal: &str, floor: &str| {
        let c = dir.path().join("cal.toml");
        std::fs::write(&c, cal).unwrap();
        let cfg = dir.path().join("o.toml");
        std::fs::write(&cfg, format!("calibration = {:?}\n[source]\nkind = \"replay\"\nreplay = \"x\"\n[floor]\n{floor}\n", c.to_str().unwrap())).unwrap();
        oresight(&["check-config", cfg.to_str().unwrap()])
    };
    assert!(check(good, "").ok, "{}", check(good, "").stderr);
    for (from, to, field, says) in [
        ("[0.0, 0.0, 1.0]]", "[0.0, 0.0, 1.0, 0.0]]", "K", "3x3"),
        (
            "t_mm = [0.0, 65.0, 0.0]",
            "t_mm = [0.0, 65.0, 0.0, 1.0]",
            "t_mm",
            "expected 3 values, found 4",
        ),
        (
            "dist = [-0.12, 0.05, 0.0002, -0.0001, 0.0]",
            "dist = [-0.12, 0.05, 0.0002, -0.0001, 0.0, 0.1, 0.2, 0.3]",
            "dist",
            "rational model",
        ),
        (
            "t_mm = [0.0, 65.0, 0.0]",
            "t_mm = [0.0, 65.0, 0.0]\nimage_size = [2048, 1536, 3]",
            "image_size",
            "expected 2 values, found 3",
        ),
    ] {
        let cal = good.replacen(from, to, 1);
        let out = check(&cal, "");
        assert!(!out.ok, "{field}: accepted");
        assert!(
            out.stderr.contains(field) && out.stderr.contains(says),
            "{field}: {}",
            out.stderr
        );
    }
    let out = check(good, "normal = [0.0, 0.0, 1.0, 0.0]");
    assert!(
        !out.ok
            && out.stderr.contains("normal")
            && out.stderr.contains("expected 3 values, found 4"),
        "{}",
        out.stderr
    );
}

#[test]
fn a_nan_in_a_calibration_file_names_its_field() {
    // Before: the message said "K/dist/R/t_mm" whichever held it.
    let dir = tempfile::tempdir().unwrap();
    let c = dir.path().join("cal.toml");
    std::fs::write(&c, "K = [[1740.0, 0.0, 1024.0], [0.0, 1740.0, 768.0], [0.0, 0.0, 1.0]]\ndist = [-0.12, 0.05, 0.0002, -0.0001, 0.0]\nR = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\nt_mm = [0.0, nan, 0.0]\n").unwrap();
    let cfg = dir.path().join("o.toml");
    std::fs::write(
        &cfg,
        format!(
            "calibration = {:?}\n[source]\nkind = \"replay\"\nreplay = \"x\"\n",
            c.to_str().unwrap()
        ),
    )
    .unwrap();
    let out = oresight(&["check-config", cfg.to_str().unwrap()]);
    assert!(
        !out.ok && out.stderr.contains("field `t_mm`: holds NaN"),
        "{}",
        out.stderr
    );
}

#[test]
fn a_full_disk_fails_the_run_and_leaves_only_whole_files() {
    // Before: exit 0 with "2 publish errors", a results file ending
    // mid-object and truncated label PNGs. A 64 KiB tmpfs in a private
    // mount namespace (`unshare -r -m`) is the full disk.
    let host = tempfile::tempdir().unwrap();
    let disk = host.path().join("disk");
    let kept = host.path().join("kept");
    std::fs::create_dir_all(&disk).unwrap();
    let script = format!(
        "mount -t tmpfs -o size=64k tmpfs {d} && {bin} replay sim-frames/winze-a --labels-out {d}/lab --results-out {d}/r.jsonl; echo \"exit=$?\" >&2; cp -r {d} {k}; \
         umount {d} && mount -t tmpfs -o size=8k tmpfs {d} && {bin} replay sim-frames/winze-a --results-out {d}/small.jsonl; cp {d}/small.jsonl {k}/",
        d = disk.display(),
        k = kept.display(),
        bin = env!("CARGO_BIN_EXE_oresight")
    );
    let out = Command::new("unshare")
        .args(["-r", "-m", "sh", "-c", &script])
        .current_dir(root())
        .env("ORESIGHT_LOG", "warn")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("No space left on device"),
        "the disk filled: {err}"
    );
    assert!(
        err.contains("exit=1") && err.contains("could not be written"),
        "{err}"
    );
    let mut pngs = 0;
    for e in std::fs::read_dir(kept.join("lab")).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        assert!(!name.starts_with(".part-"), "a part file was left: {name}");
        image::open(&p).unwrap_or_else(|e| panic!("{name} is not a whole PNG: {e}"));
        pngs += 1;
    }
    assert!(pngs < 3, "the disk was too small for every label image");
    let text = std::fs::read_to_string(kept.join("r.jsonl")).unwrap();
    assert!(text.is_empty() || text.ends_with('\n'));
    for line in text.lines() {
        serde_json::from_str::<serde_json::Value>(line)
            .unwrap_or_else(|e| panic!("a part line: {e}"));
    }
    // Two results fit in 8 KiB, the third is taken back off the file.
    let small = std::fs::read_to_string(kept.join("small.jsonl")).unwrap();
    assert!(
        small.ends_with('\n') && small.lines().count() < 3,
        "{} lines",
        small.lines().count()
    );
    for line in small.lines() {
        serde_json::from_str::<serde_json::Value>(line)
            .unwrap_or_else(|e| panic!("a part line: {e}"));
    }
    // A device that is always full.
    let out = oresight(&["replay", "sim-frames/winze-a", "--results-out", "/dev/full"]);
    assert!(
        !out.ok && out.stderr.contains("could not be written"),
        "{}",
        out.stderr
    );
}

#[test]
fn evaluate_names_every_label_and_result_it_cannot_use() {
    // Before: exit 0, "3 without a result", nothing on stderr.
    let dir = tempfile::tempdir().unwrap();
    let (res, lab) = (dir.path().join("r.jsonl"), dir.path().join("lab"));
    let out = oresight(&[
        "replay",
        "sim-frames/winze-a",
        "--results-out",
        res.to_str().unwrap(),
        "--labels-out",
        lab.to_str().unwrap(),
    ]);
    assert!(out.ok, "{}", out.stderr);
    let eval = |res: &std::path::Path, lab: &std::path::Path| {
        oresight(&[
            "evaluate",
            "--recording",
            "sim-frames/winze-a",
            "--results",
            res.to_str().unwrap(),
            "--labels",
            lab.to_str().unwrap(),
        ])
    };
    let out = eval(&res, &dir.path().join("nolabels"));
    assert!(
        !out.ok && out.stderr.contains("nolabels: no such directory"),
        "{}",
        out.stderr
    );
    // Frame 0's labels blank (its region ids gone), frame 1's truncated,
    // frame 2's an 8-bit PNG.
    image::ImageBuffer::<image::Luma<u16>, _>::new(2048, 1536)
        .save(lab.join("000000.png"))
        .unwrap();
    let png = std::fs::read(lab.join("000001.png")).unwrap();
    std::fs::write(lab.join("000001.png"), &png[..png.len() / 2]).unwrap();
    image::GrayImage::new(2048, 1536)
        .save(lab.join("000002.png"))
        .unwrap();
    let out = eval(&res, &lab);
    assert!(out.ok, "scoring goes on: {}", out.stderr);
    assert!(out.stderr.contains("frame 0: region ids"), "{}", out.stderr);
    assert!(
        out.stderr.contains("000001.png")
            && out.stderr.contains("frame 1 scored as finding nothing"),
        "{}",
        out.stderr
    );
    assert!(
        out.stderr.contains("000002.png") && out.stderr.contains("16-bit"),
        "{}",
        out.stderr
    );
    // A result of another schema is refused, naming the line.
    let text = std::fs::read_to_string(&res)
        .unwrap()
        .replacen("ore-result/1", "ore-result/9", 1);
    let res9 = dir.path().join("r9.jsonl");
    std::fs::write(&res9, text).unwrap();
    let out = eval(&res9, &lab);
    assert!(
        !out.ok && out.stderr.contains("line 1: schema \"ore-result/9\""),
        "{}",
        out.stderr
    );
}

/// A malformed `frames.csv` is refused before any frame is read, naming
/// the file and, for a bad row, its line number and text.
#[test]
fn a_malformed_frames_csv_is_refused_naming_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    copy_dir(&sim_recording(), &rec);
    for (csv, says) in [
        ("", "the first line must be the header"),
        (
            "index;rgb_ts_ns;tof_ts_ns\n0;0;0\n",
            "the first line must be the header",
        ),
        (
            "index,rgb_ts_ns,tof_ts_ns\n0,0,0\n1,100,x\n",
            "line 3: expected three unsigned integers, got \"1,100,x\"",
        ),
        (
            "index,rgb_ts_ns,tof_ts_ns\n0,0,0\n\n1,100\n",
            "line 4: expected three unsigned integers, got \"1,100\"",
        ),
        (
            "index,rgb_ts_ns,tof_ts_ns\n0,-5,0\n",
            "line 2: expected three unsigned integers, got \"0,-5,0\"",
        ),
        ("index,rgb_ts_ns,tof_ts_ns\n", "lists no frames"),
    ] {
        std::fs::write(rec.join("frames.csv"), csv).unwrap();
        let res = dir.path().join("r.jsonl");
        let out = oresight(&[
            "replay",
            rec.to_str().unwrap(),
            "--results-out",
            res.to_str().unwrap(),
        ]);
        assert!(!out.ok, "{csv:?} was accepted");
        assert!(
            out.stderr.contains("frames.csv") && out.stderr.contains(says),
            "{csv:?}: {}",
            out.stderr
        );
        assert!(!out.stderr.contains("panicked"), "{}", out.stderr);
        assert!(
            std::fs::read_to_string(&res).map_or(true, |s| s.is_empty()),
            "no results from a refused recording"
        );
    }
}
