//! Camera models and the RGB/ToF rig: RGB intrinsics with OpenCV's
//! distortion, the rigid ToF-to-RGB transform, the calibration file, and the
//! cross-calibration that estimates them from views of a circle-grid board.
//!
//! Pipeline of `calibrate`: `blobs` (circle candidates) -> `grid` (ordered
//! circles) -> `zhang` (RGB intrinsics) and `rays` + `tof` (the ToF lens
//! from its own cloud, then 3D circle centres) -> `pnp` (ToF-to-RGB pose over all views) -> `rig` (the whole
//! solve, and the figures for the report). Everything here is pure: images
//! and points in, numbers out; only `file` reads or writes.

pub mod blobs;
pub mod board;
pub mod bundle;
pub mod file;
pub mod grid;
pub mod homography;
pub mod lm;
pub mod model;
pub mod pnp;
pub mod rays;
pub mod report;
pub mod rig;
pub mod summary;
pub mod tof;
pub mod zhang;

pub use file::{
    load_calibration, write_calibration, CalibrationError, CalibrationFile, Provenance, Sigmas,
};
pub use model::{Calibration, Distortion, Intrinsics};
