//! Which build this is: the crate version and the git commit it was built
//! from (recorded by build.rs), for `--version`, every result and every
//! calibration file, so that a result can be traced to the build that made
//! it.

/// `0.1.0 (commit 1a2b3c4d5e6f)`.
pub const VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (commit ",
    env!("ORESIGHT_COMMIT"),
    ")"
);

/// `oresight 0.1.0 (commit 1a2b3c4d5e6f)`: what results and calibration
/// files carry.
pub const BUILD: &str = concat!(
    "oresight ",
    env!("CARGO_PKG_VERSION"),
    " (commit ",
    env!("ORESIGHT_COMMIT"),
    ")"
);
