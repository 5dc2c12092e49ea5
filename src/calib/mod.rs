//! Camera models and the RGB/ToF rig: RGB intrinsics with OpenCV's
//! distortion, the rigid ToF-to-RGB transform, and the calibration file.
//!
//! The estimation (circle grids, Zhang, PnP) lands here with the
//! calibration issue; what exists now is the model every other stage uses.
//! `model` is pure geometry; `file` is the only part that reads or writes.

pub mod file;
pub mod model;

pub use file::{load_calibration, CalibrationError, CalibrationFile};
pub use model::{Calibration, Distortion, Intrinsics};
