//! Logs: human-readable on a terminal; straight to journald with structured
//! fields (PRIORITY, CODE_FILE, TARGET, the event's own fields) when systemd
//! started us with stderr on the journal; JSON lines otherwise (log
//! shippers read those without guessing).

use std::io::IsTerminal;
use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::EnvFilter;

pub fn init(verbose: u8) {
    let default = match verbose {
        0 => "info",
        1 => "debug",
        _ => "trace",
    };
    let filter =
        EnvFilter::try_from_env("ORESIGHT_LOG").unwrap_or_else(|_| EnvFilter::new(default));
    if on_journal() {
        if let Ok(journal) = tracing_journald::layer() {
            let journal = journal.with_syslog_identifier("oresight".into());
            tracing_subscriber::registry()
                .with(filter)
                .with(journal)
                .init();
            return;
        }
    }
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    if std::io::stderr().is_terminal() {
        builder.init();
    } else {
        builder.json().with_current_span(false).init();
    }
}

/// Whether stderr is the journal stream systemd gave us (`JOURNAL_STREAM`
/// is "device:inode" of it; a child whose stderr was redirected keeps the
/// variable but not the stream).
fn on_journal() -> bool {
    use std::os::unix::fs::MetadataExt;
    let Some(v) = std::env::var_os("JOURNAL_STREAM") else {
        return false;
    };
    let Some((dev, ino)) = v.to_str().and_then(|s| s.split_once(':')) else {
        return false;
    };
    let Ok(meta) = std::fs::metadata("/proc/self/fd/2") else {
        return false;
    };
    dev.parse() == Ok(meta.dev()) && ino.parse() == Ok(meta.ino())
}
