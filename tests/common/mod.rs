//! Helpers shared by the integration tests: the committed recording, temp
//! copies of it, and running the real `oresight` binary.
#![allow(dead_code)]

pub mod netns;
pub mod process;

use std::path::{Path, PathBuf};
use std::process::Command;

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn sim_recording() -> PathBuf {
    root().join("sim-frames/winze-a")
}

pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

pub struct Output {
    pub ok: bool,
    pub stdout: String,
    pub stderr: String,
}

pub fn oresight(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_oresight"))
        .args(args)
        .current_dir(root())
        .env("ORESIGHT_LOG", "warn")
        .output()
        .expect("run oresight");
    Output {
        ok: out.status.success(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// `oresight evaluate ARGS --json JSON`, which must succeed: the report
/// and the command's output.
pub fn evaluate_json(args: &[&str], json: &Path) -> (serde_json::Value, Output) {
    let mut all = vec!["evaluate"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--json", json.to_str().unwrap()]);
    let out = oresight(&all);
    assert!(out.ok, "{}", out.stderr);
    let text = std::fs::read_to_string(json)
        .unwrap_or_else(|e| panic!("no report at {}: {e}", json.display()));
    (serde_json::from_str(&text).unwrap(), out)
}

/// One frame of `simulate scene` with `args` (space-separated), as `dir/name`.
pub fn simulated_scene(dir: &Path, name: &str, args: &str) -> PathBuf {
    simulated(dir, name, "scene", &format!("--frames 1 {args}"))
}

/// A `simulate calibration` recording with `args` (space-separated), as
/// `dir/name`.
pub fn simulated_calibration(dir: &Path, name: &str, args: &str) -> PathBuf {
    simulated(dir, name, "calibration", args)
}

/// `simulate KIND --out dir/name` with `args` (space-separated).
fn simulated(dir: &Path, name: &str, kind: &str, args: &str) -> PathBuf {
    let rec = dir.join(name);
    let mut all = vec!["simulate", kind, "--out", rec.to_str().unwrap()];
    all.extend(args.split_whitespace());
    let out = oresight(&all);
    assert!(out.ok, "{}", out.stderr);
    rec
}

pub fn results(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).expect("each line is one JSON object"))
        .collect()
}

/// A replay run of `rec` with results and labels written to a temp dir.
pub struct ReplayRun {
    pub dir: tempfile::TempDir,
    pub out: Output,
}

impl ReplayRun {
    pub fn results(&self) -> PathBuf {
        self.dir.path().join("r.jsonl")
    }
    pub fn labels(&self) -> PathBuf {
        self.dir.path().join("lab")
    }
    /// `oresight evaluate` of this run against the truth of `rec`.
    pub fn score(&self, rec: &Path) -> serde_json::Value {
        let (report, _) = evaluate_json(
            &[
                "--recording",
                rec.to_str().unwrap(),
                "--results",
                self.results().to_str().unwrap(),
                "--labels",
                self.labels().to_str().unwrap(),
            ],
            &self.dir.path().join("score.json"),
        );
        report
    }
}

/// The default config (`config/oresight.toml`) with its `[floor]` section
/// replaced by `floor` and, when given, its calibration path: a new file
/// in `dir`.
pub fn config_with_floor(dir: &Path, calibration: Option<&Path>, floor: &str) -> PathBuf {
    let text = std::fs::read_to_string(root().join("config/oresight.toml")).unwrap();
    let (head, rest) = text.split_once("[floor]").unwrap();
    let tail = &rest[rest.find("\n[classify]").unwrap()..];
    let head = match calibration {
        Some(c) => head.replace(
            "calibration = \"calibration.toml\"",
            &format!("calibration = {:?}", c.to_str().unwrap()),
        ),
        None => head.to_string(),
    };
    let n = std::fs::read_dir(dir).unwrap().count();
    let path = dir.join(format!("oresight-{n}.toml"));
    std::fs::write(&path, format!("{head}[floor]\n{floor}\n{tail}")).unwrap();
    path
}

pub fn replay_to_temp(rec: &Path) -> ReplayRun {
    replay_to_temp_with(rec, &[])
}

/// `replay_to_temp` with more arguments for `replay`.
pub fn replay_to_temp_with(rec: &Path, args: &[&str]) -> ReplayRun {
    let dir = tempfile::tempdir().unwrap();
    let (res, lab) = (dir.path().join("r.jsonl"), dir.path().join("lab"));
    let mut all = vec![
        "replay",
        rec.to_str().unwrap(),
        "--results-out",
        res.to_str().unwrap(),
        "--labels-out",
        lab.to_str().unwrap(),
    ];
    all.extend_from_slice(args);
    let out = oresight(&all);
    ReplayRun { dir, out }
}

/// A plain HTTP/1.1 request to the daemon's default 127.0.0.1:8080 (inside
/// a test's own network namespace): status, headers, body.
pub fn http(method: &str, path: &str) -> (u16, String, Vec<u8>) {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect("127.0.0.1:8080").unwrap();
    s.set_read_timeout(Some(std::time::Duration::from_secs(10)))
        .unwrap();
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\nContent-Length: 0\r\n\r\n"
    )
    .unwrap();
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    let split = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("a header block");
    let head = String::from_utf8_lossy(&raw[..split]).to_string();
    let status = head.split(' ').nth(1).unwrap().parse().unwrap();
    (status, head, raw[split + 4..].to_vec())
}
