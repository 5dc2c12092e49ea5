//! Tests that open sockets run in a private network namespace with
//! loopback only (`unshare -r -n`): camera discovery broadcasts on every
//! interface, and nothing a test does may reach the machine's network.
//! Inside, fixed ports (8080, 7878, 1883) are the test's own.

use std::process::Command;
use std::sync::Mutex;

const IN_NETNS: &str = "ORESIGHT_TEST_IN_NETNS";

/// One isolated test at a time per test binary: each one streams or
/// processes full-size frames.
static SERIAL: Mutex<()> = Mutex::new(());

/// Runs `body` in a private network namespace: the outer call re-executes
/// this test under `unshare -r -n` and asserts it passed there.
pub fn isolated(name: &str, body: impl FnOnce()) {
    isolated_with(name, &[], body)
}

/// `isolated`, with more `unshare` namespaces (`-m`: mounts of its own).
pub fn isolated_with(name: &str, more: &[&str], body: impl FnOnce()) {
    if std::env::var_os(IN_NETNS).is_some() {
        setup_loopback();
        body();
        return;
    }
    let _one = SERIAL.lock().unwrap_or_else(|p| p.into_inner());
    let exe = std::env::current_exe().unwrap();
    let out = Command::new("unshare")
        // -r: a user namespace too, so that a developer without root can
        // run these tests (as root it changes nothing).
        .args(["-r", "-n"])
        .args(more)
        .arg("--")
        .arg(&exe)
        .args(["--exact", name, "--nocapture", "--test-threads", "1"])
        .env(IN_NETNS, "1")
        .output()
        .expect("run unshare (util-linux)");
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && text.contains("1 passed"),
        "{name} in its network namespace (`unshare -r -n`: util-linux, and unprivileged user namespaces or root):\n{text}"
    );
}

/// Loopback up with a second address (a second camera), and nothing else:
/// refused while any other interface exists.
fn setup_loopback() {
    let interfaces: Vec<String> = std::fs::read_to_string("/proc/net/dev")
        .unwrap()
        .lines()
        .skip(2)
        .filter_map(|l| l.split(':').next().map(|n| n.trim().to_string()))
        .collect();
    assert_eq!(
        interfaces,
        ["lo"],
        "refusing to run: this namespace has {interfaces:?}"
    );
    for args in [
        &["link", "set", "lo", "up"][..],
        &["addr", "add", "127.0.0.2/8", "dev", "lo"],
    ] {
        let st = Command::new("ip")
            .args(args)
            .status()
            .expect("run ip (iproute2)");
        assert!(st.success(), "ip {args:?}");
    }
}
