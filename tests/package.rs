//! The Debian package, built with `cargo deb` from this build: what it
//! holds (checked with dpkg-deb anywhere), and, where the test runs as root
//! on a machine without oresight installed (CI), the whole round trip:
//! install, the installed files and unit, an upgrade over a site's edited
//! config, and a purge that leaves the machine as it was.

mod common;

use common::root;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Runs `cmd args`, which must succeed: its standard output.
fn ok(cmd: &str, args: &[&str]) -> String {
    let out = Command::new(cmd)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("run {cmd}: {e}"));
    assert!(
        out.status.success(),
        "{cmd} {args:?}: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn succeeds(cmd: &str, args: &[&str]) -> bool {
    Command::new(cmd)
        .args(args)
        .output()
        .is_ok_and(|o| o.status.success())
}

/// `cargo deb` over the binary the tests run (no second build), with
/// Debian revision `revision`, into `dir`.
fn build_deb(dir: &Path, revision: u32) -> PathBuf {
    let path = dir.join(format!("oresight-{revision}.deb"));
    let out = Command::new(env!("CARGO"))
        .args([
            "deb",
            "--no-build",
            "--deb-revision",
            &revision.to_string(),
            "--output",
        ])
        .arg(&path)
        .current_dir(root())
        .output()
        .expect("run cargo");
    assert!(
        out.status.success(),
        "cargo deb (install it: cargo install --locked cargo-deb): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    path
}

const FILES: &[&str] = &[
    "/usr/bin/oresight",
    "/lib/systemd/system/oresight.service",
    "/etc/oresight/oresight.toml",
    "/etc/oresight/calibration.toml",
    "/usr/share/oresight/config/oresight.toml",
    "/usr/share/oresight/config/calibration.toml",
    "/usr/share/oresight/sim-frames/winze-a/frames.csv",
    "/usr/share/oresight/sim-frames/winze-a/rgb/000000.png",
    "/usr/share/doc/oresight/README.md",
    "/usr/share/doc/oresight/docs/service.md",
    "/usr/share/doc/oresight/copyright",
];

/// What must be absent before the install and after the purge.
fn traces() -> Vec<String> {
    let mut t: Vec<String> = [
        "/etc/oresight",
        "/var/lib/oresight",
        "/usr/bin/oresight",
        "/usr/share/oresight",
    ]
    .iter()
    .filter(|p| Path::new(p).exists())
    .map(|p| p.to_string())
    .collect();
    for db in ["passwd", "group"] {
        if succeeds("getent", &[db, "oresight"]) {
            t.push(format!("{db} entry oresight"));
        }
    }
    t
}

/// The effective config `check-config` prints for `file`, from `[segment]`
/// on (the method's keys, not the site's source or publishers).
fn method_keys(file: &Path) -> Result<String, String> {
    let out = Command::new(env!("CARGO_BIN_EXE_oresight"))
        .arg("check-config")
        .arg(file)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).to_string());
    }
    let from = text.find("[segment]").expect("a [segment] section");
    let to = text.find("[publish").unwrap_or(text.len());
    Ok(text[from..to].to_string())
}

/// The site config the package puts in /etc: with cameras filled in it is
/// refused for the placeholder calibration, by name and with what to do;
/// with a calibration it is valid, and its method (segmentation, edges,
/// floor, classification) is exactly the shipped default's.
#[test]
fn the_packaged_site_config_names_what_is_missing_and_keeps_the_default_method() {
    let tmp = tempfile::tempdir().unwrap();
    let site = tmp.path().join("oresight.toml");
    let text = std::fs::read_to_string(root().join("packaging/oresight.toml"))
        .unwrap()
        .replace("camera = \"\"", "camera = \"10.1.1.20\"");
    std::fs::write(&site, text).unwrap();
    std::fs::copy(
        root().join("packaging/calibration.toml"),
        tmp.path().join("calibration.toml"),
    )
    .unwrap();
    let err = method_keys(&site).unwrap_err();
    assert!(
        err.contains("calibration.toml")
            && err.contains("holds no calibration yet")
            && err.contains("oresight calibrate"),
        "{err}"
    );
    std::fs::copy(
        root().join("config/calibration.toml"),
        tmp.path().join("calibration.toml"),
    )
    .unwrap();
    assert_eq!(
        method_keys(&site).unwrap(),
        method_keys(&root().join("config/oresight.toml")).unwrap()
    );
}

#[test]
fn the_debian_package_installs_upgrades_keeping_site_edits_and_purges() {
    let tmp = tempfile::tempdir().unwrap();
    let deb = build_deb(tmp.path(), 1);
    let deb_s = deb.to_str().unwrap();

    // What the package says and holds, read without installing it.
    let fields = ok(
        "dpkg-deb",
        &["-f", deb_s, "Package", "Version", "Depends", "Architecture"],
    );
    assert!(fields.contains("Package: oresight"), "{fields}");
    assert!(
        fields.contains(&format!("Version: {}-1", env!("CARGO_PKG_VERSION"))),
        "{fields}"
    );
    assert!(fields.contains("Architecture: amd64"), "{fields}");
    for dep in ["libaravis-0.8-0", "adduser"] {
        assert!(fields.contains(dep), "Depends lacks {dep}: {fields}");
    }
    let contents = ok("dpkg-deb", &["-c", deb_s]);
    for f in FILES {
        assert!(
            contents.contains(&format!(".{f}")),
            "{f} not in the package:\n{contents}"
        );
    }
    let control = tmp.path().join("control");
    ok("dpkg-deb", &["-e", deb_s, control.to_str().unwrap()]);
    let conffiles = std::fs::read_to_string(control.join("conffiles")).unwrap();
    for f in [
        "/etc/oresight/oresight.toml",
        "/etc/oresight/calibration.toml",
    ] {
        assert!(
            conffiles.lines().any(|l| l == f),
            "{f} is no conffile: {conffiles}"
        );
    }
    for s in ["postinst", "prerm", "postrm"] {
        ok("sh", &["-n", control.join(s).to_str().unwrap()]);
    }

    let root_here = ok("id", &["-u"]).trim() == "0";
    if !root_here || succeeds("dpkg", &["-s", "oresight"]) {
        eprintln!(
            "not root, or oresight is installed here: the install/upgrade/purge round trip runs in CI (as root, on a clean machine)"
        );
        return;
    }
    let before = traces();
    assert!(before.is_empty(), "the machine already has {before:?}");

    // Install: every file the package lists is there, the binary runs from
    // /usr/bin, the installed unit verifies, the user and state exist.
    ok("dpkg", &["-i", deb_s]);
    let listed = ok("dpkg", &["-L", "oresight"]);
    for f in FILES {
        assert!(listed.lines().any(|l| l == *f), "dpkg -L lacks {f}");
        assert!(Path::new(f).is_file(), "{f} is not installed");
    }
    let version = ok("/usr/bin/oresight", &["--version"]);
    assert!(
        version.starts_with(&format!("oresight {} (commit ", env!("CARGO_PKG_VERSION"))),
        "{version}"
    );
    let verify = Command::new("systemd-analyze")
        .args(["verify", "/lib/systemd/system/oresight.service"])
        .output()
        .expect("run systemd-analyze");
    let said = String::from_utf8_lossy(&verify.stderr).to_string();
    assert!(
        verify.status.success() && said.trim().is_empty(),
        "systemd-analyze verify: {said}"
    );
    let user = ok("getent", &["passwd", "oresight"]);
    let uid: u32 = user.split(':').nth(2).unwrap().parse().unwrap();
    assert!(uid < 1000, "a system user: {user}");
    assert!(user.contains(":/var/lib/oresight:"), "{user}");
    let state = ok("stat", &["-c", "%U %a", "/var/lib/oresight"]);
    assert_eq!(state.trim(), "oresight 750");
    let conf = ok("stat", &["-c", "%G %a", "/etc/oresight/oresight.toml"]);
    assert_eq!(conf.trim(), "oresight 640");
    // As installed, the site config asks for its cameras and calibration by name.
    let check = Command::new("/usr/bin/oresight")
        .args(["check-config", "/etc/oresight/oresight.toml"])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&check.stderr);
    assert!(
        !check.status.success() && said.contains("`source.rgb.camera`"),
        "{said}"
    );
    // The packaged demo recording and defaults replay.
    let replay = Command::new("/usr/bin/oresight")
        .args([
            "replay",
            "/usr/share/oresight/sim-frames/winze-a",
            "--calibration",
            "/usr/share/oresight/config/calibration.toml",
            "--results-out",
            "/dev/null",
        ])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&replay.stderr);
    assert!(
        replay.status.success() && said.contains("frames 3 published"),
        "{said}"
    );

    // Upgrade over a site's edits: the edited conffile stays as edited.
    let site = "/etc/oresight/oresight.toml";
    let edited = std::fs::read_to_string(site)
        .unwrap()
        .replace("camera = \"\"", "camera = \"10.1.1.20\"");
    std::fs::write(site, &edited).unwrap();
    let deb2 = build_deb(tmp.path(), 2);
    ok("dpkg", &["-i", deb2.to_str().unwrap()]);
    let status = ok("dpkg", &["-s", "oresight"]);
    assert!(
        status.contains(&format!("Version: {}-2", env!("CARGO_PKG_VERSION"))),
        "{status}"
    );
    assert_eq!(
        std::fs::read_to_string(site).unwrap(),
        edited,
        "the site's edit survives"
    );

    // Remove keeps what a site made (its config, results, the user);
    // purge then leaves nothing.
    ok("dpkg", &["-r", "oresight"]);
    assert!(!Path::new("/usr/bin/oresight").exists());
    assert_eq!(
        std::fs::read_to_string(site).unwrap(),
        edited,
        "remove keeps the config"
    );
    assert!(
        Path::new("/var/lib/oresight").is_dir(),
        "remove keeps the results"
    );
    assert!(
        succeeds("getent", &["passwd", "oresight"]),
        "remove keeps the user"
    );
    ok("dpkg", &["--purge", "oresight"]);
    assert!(!succeeds("dpkg", &["-s", "oresight"]));
    let after = traces();
    assert!(after.is_empty(), "left behind by the purge: {after:?}");
}
