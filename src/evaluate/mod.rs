//! Scoring against ground truth: how well a replay run's label images and
//! results match a recording's truth (`scene`), and how close an estimated
//! calibration is to the true rig (`calibration`), and how much of the true
//! outlines the image shows at all (`visibility`). These are pure: label
//! buffers and result structs in, numbers out. `run` reads a run's files
//! and scores them frame by frame, for `oresight evaluate`.

pub mod calibration;
pub mod feature;
pub mod partition;
pub mod run;
pub mod scene;
pub mod visibility;

pub use calibration::{score_calibration, CalibrationScore};
pub use partition::{adjusted_rand_index, variation_of_information, Contingency};
pub use scene::{score_frame, FrameScore, Overall, TruthObject};
