//! The ToF cloud in the RGB camera's view: projection into the RGB image with
//! occlusion handling (`project`), the winze floor plane (`floor`) and the
//! removal of isolated returns such as dust (`speckle`).
//! Pure geometry: no I/O, no configuration parsing.

pub mod floor;
pub mod project;
pub mod speckle;

pub use floor::{fit_floor, FloorError, FloorFit, FloorParams, Plane};
pub use project::{view_from_rgb, ProjectedCloud, ProjectedPoint, RgbView};
