//! The one progress bar of the long commands (replay, record, simulate,
//! fit-floor, calibrate): on a terminal only, so logs and pipes stay clean.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;

/// A bar of `len` steps (a spinner when the length is unknown) labelled
/// `doing` before it and `unit` after the count; hidden unless standard
/// error is a terminal.
pub fn bar(len: Option<u64>, doing: &str, unit: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let b = len.map_or_else(ProgressBar::new_spinner, ProgressBar::new);
    let count = if len.is_some() {
        "{pos}/{len}"
    } else {
        "{pos}"
    };
    b.set_style(
        ProgressStyle::with_template(&format!(
            "{doing} {{spinner}} [{{elapsed_precise}}] {{bar:40}} {count} {unit} {{msg}}"
        ))
        .expect("a valid progress template"),
    );
    b
}
