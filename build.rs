//! Records the git commit the binary is built from (`ORESIGHT_COMMIT`), so
//! that `oresight --version`, every result and every calibration file say
//! which build made them. Outside a git checkout (a source tarball) the
//! commit is "unknown".

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    let text = String::from_utf8_lossy(&out.stdout).trim().to_string();
    (out.status.success() && !text.is_empty()).then_some(text)
}

fn main() {
    let commit = git(&["rev-parse", "--short=12", "HEAD"]).unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=ORESIGHT_COMMIT={commit}");
    // HEAD moves on a commit or a checkout: HEAD itself, and the branch it
    // names (worktrees keep both elsewhere, so git says where). A path
    // that does not exist would rerun this on every build: left out.
    let branch = git(&["symbolic-ref", "-q", "HEAD"]);
    for name in ["HEAD", "packed-refs"].into_iter().chain(branch.as_deref()) {
        if let Some(p) = git(&["rev-parse", "--git-path", name]) {
            if std::path::Path::new(&p).exists() {
                println!("cargo:rerun-if-changed={p}");
            }
        }
    }
    println!("cargo:rerun-if-changed=build.rs");
}
