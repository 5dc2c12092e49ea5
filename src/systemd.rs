//! Talking to systemd (`Type=notify`): READY once the source has delivered
//! a pair, a STATUS line with the rates, and WATCHDOG keep-alives only
//! while no pipeline stage hangs on one frame, so that systemd restarts a
//! stuck daemon (`WatchdogSec`). Without `NOTIFY_SOCKET` every call is a
//! no-op, so the same binary runs from a shell.

use crate::telemetry::{stuck_stage, Telemetry};
use sd_notify::NotifyState;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// A stage on one item longer than this is stuck even with a long WatchdogSec.
const MIN_STUCK: Duration = Duration::from_secs(5);

fn send(states: &[NotifyState]) {
    if let Err(e) = sd_notify::notify(states) {
        tracing::debug!("systemd notification failed: {e}");
    }
}

pub fn reloading() {
    send(&[NotifyState::Reloading]);
}

pub fn reloaded() {
    send(&[NotifyState::Ready]);
}

pub fn stopping() {
    send(&[NotifyState::Stopping]);
}

/// Runs until `done`: READY, STATUS, and the watchdog.
pub fn supervise(t: &Telemetry, done: &AtomicBool) {
    let watchdog = sd_notify::watchdog_enabled();
    // Keep-alives at a third of the timeout: two may be late without a restart.
    let tick = watchdog.map_or(Duration::from_secs(1), |w| {
        (w / 3).min(Duration::from_secs(1))
    });
    let stuck_after = watchdog.map_or(MIN_STUCK, |w| (w / 2).max(MIN_STUCK));
    let (mut ready, mut stuck_logged, mut last_status) = (false, false, Instant::now());
    while !done.load(Ordering::Relaxed) {
        if !ready && t.since_last_capture().is_some() {
            send(&[NotifyState::Ready, NotifyState::Status("source delivering")]);
            tracing::info!("ready: the source delivers frame pairs");
            ready = true;
        }
        if watchdog.is_some() {
            match stuck_stage(&t.progress.busy(), stuck_after) {
                None => {
                    send(&[NotifyState::Watchdog]);
                    stuck_logged = false;
                }
                Some((stage, d)) if !stuck_logged => {
                    tracing::error!(
                        "the {} stage has been on one frame for {:.0} s: no more watchdog keep-alives, systemd will restart the daemon",
                        stage.name(),
                        d.as_secs_f64()
                    );
                    stuck_logged = true;
                }
                Some(_) => {}
            }
        }
        if last_status.elapsed() >= Duration::from_secs(5) {
            let status = format!(
                "{:.1} results/s; {}",
                t.results_per_s(),
                t.health(Duration::from_secs(5)).reason
            );
            send(&[NotifyState::Status(&status)]);
            last_status = Instant::now();
        }
        // Short slices, so that the end of the run is not held up.
        let until = Instant::now() + tick;
        while Instant::now() < until && !done.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}
