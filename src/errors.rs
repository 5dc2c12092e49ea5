//! An error with its causes as one line, for messages that outlive the
//! error value (a skipped frame's warning, a counter's reason). Each error
//! type says what failed and keeps the cause as its `source`, so that the
//! cause is printed once: by this, or by `anyhow`'s `{:#}` in the CLI.

/// "what failed: why: why of that".
pub fn chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut out = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        out.push_str(": ");
        out.push_str(&c.to_string());
        cause = c.source();
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn each_cause_once() {
        let e = crate::recording::RecordingError::Io {
            path: "x.png".into(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "No such file or directory"),
        };
        assert_eq!(
            super::chain(&e),
            "x.png: cannot read: No such file or directory"
        );
    }
}
