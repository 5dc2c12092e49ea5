//! Signals: SIGINT and SIGTERM stop the command cleanly (the pipeline
//! drains, sinks flush); SIGHUP reloads the daemon's configuration (`run`)
//! and is logged and ignored by the other commands; SIGPIPE ends a tool
//! whose output was closed (`oresight evaluate ... | head -1`) quietly.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// What SIGHUP does: re-read the configuration and hand it on.
pub type OnHup = Box<dyn Fn() + Send>;

/// A flag set by SIGINT or SIGTERM; SIGHUP calls `on_hup` (on the signal
/// thread, never in the handler) or, without one, is logged and ignored.
pub fn stop_flag(on_hup: Option<OnHup>) -> Arc<AtomicBool> {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    let stop = Arc::new(AtomicBool::new(false));
    match signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) {
        Ok(mut signals) => {
            let s = stop.clone();
            std::thread::Builder::new()
                .name("signals".into())
                .spawn(move || {
                    for sig in signals.forever() {
                        if sig == SIGHUP {
                            match &on_hup {
                                Some(f) => f(),
                                None => tracing::warn!(
                                    "SIGHUP ignored: only `oresight run` reloads its configuration"
                                ),
                            }
                        } else {
                            s.store(true, Ordering::Relaxed);
                        }
                    }
                })
                .expect("spawn the signal thread");
        }
        Err(e) => tracing::warn!(
            "cannot install the SIGINT/SIGTERM handler ({e}); stopping will not flush results"
        ),
    }
    stop
}

/// Restores SIGPIPE's default action (Rust ignores it, and a closed stdout
/// then panics in `println!`). Not for the daemon: a reader of its standard
/// output going away must not kill it.
pub fn quiet_on_closed_pipe() {
    // SAFETY: signal() sets a process-wide disposition; nothing else in
    // oresight installs a SIGPIPE handler.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
