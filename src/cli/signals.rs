//! Signals: SIGINT and SIGTERM stop the command cleanly (the pipeline
//! drains, sinks flush); SIGHUP, which a daemon must survive, is logged and
//! ignored until configuration reload exists; SIGPIPE ends a tool whose
//! output was closed (`oresight evaluate ... | head -1`) quietly.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A flag set by SIGINT or SIGTERM; SIGHUP no longer ends the process.
pub fn stop_flag() -> Arc<AtomicBool> {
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
                            tracing::warn!("SIGHUP: configuration reload is not built yet; ignored (restart to apply a new config)");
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
