//! The ToF cloud in the RGB camera's view: projection into the RGB image with
//! occlusion handling (`project`) and the removal of isolated returns such
//! as dust (`speckle`). The floor plane it is measured against is `plane`'s.
//! Pure geometry: no I/O, no configuration parsing.

pub mod no_depth;
pub mod project;
pub mod speckle;

pub use crate::plane::{fit_floor, FloorError, FloorFit, FloorParams, Plane};
pub use project::{view_from_rgb, ProjectedCloud, ProjectedPoint, RgbView};
