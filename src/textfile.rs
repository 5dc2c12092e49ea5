//! Reading the small text files oresight is configured by (config,
//! calibration, `recording.toml`, `frames.csv`): only regular files, and
//! only up to a size no such file reaches, so that `/dev/zero` or a named
//! pipe is an error instead of a hang.

use std::io::Read;
use std::path::Path;

/// The largest TOML file read (a config or calibration is a few kB).
pub const MAX_TOML_BYTES: u64 = 1 << 20;
/// The largest `frames.csv` read (about 40 bytes a pair: a million pairs).
pub const MAX_CSV_BYTES: u64 = 64 << 20;

/// Reads `path` as UTF-8 text if it is a regular file of at most `max` bytes.
pub fn read_bounded(path: &Path, max: u64) -> std::io::Result<String> {
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a regular file",
        ));
    }
    if meta.len() > max {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "{} bytes; a file of this kind is at most {max} bytes",
                meta.len()
            ),
        ));
    }
    let mut text = String::new();
    // `take` too: the file may grow between the check and the read.
    std::fs::File::open(path)?
        .take(max)
        .read_to_string(&mut text)?;
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_and_oversized_files_are_refused() {
        assert!(read_bounded(Path::new("/dev/zero"), MAX_TOML_BYTES)
            .unwrap_err()
            .to_string()
            .contains("not a regular file"));
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("big.toml");
        std::fs::write(&p, vec![b'#'; 2000]).unwrap();
        assert!(read_bounded(&p, 1000)
            .unwrap_err()
            .to_string()
            .contains("2000 bytes"));
        assert_eq!(read_bounded(&p, 2000).unwrap().len(), 2000);
    }
}
