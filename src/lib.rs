//! oresight: sees ore above a winze with an RGB camera and a ToF camera.
//!
//! The crate is a pipeline; the module tree shows it (see ARCHITECTURE.md):
//! `source` (replay, cameras) -> `segment` -> `cloud` + `classify` ->
//! `publish`, wired by `pipeline`. `calib` holds the camera models, `frame`
//! the frame types, `recording` the on-disk format, `record` its writer,
//! `result` the published contract, `sim` the synthetic winze, `draw` the
//! marks on pictures, `memory` the allocator.

pub mod bayer;
pub mod build_info;
pub mod calib;
pub mod classify;
pub mod cloud;
pub mod config;
pub mod daemon;
pub mod draw;
pub mod errors;
pub mod evaluate;
pub mod fake_camera;
pub mod frame;
pub mod memory;
pub mod meta;
pub mod pipeline;
pub mod plane;
pub mod processed;
pub mod publish;
pub mod queue;
pub mod raster;
pub mod record;
pub mod recording;
pub mod result;
pub mod segment;
pub mod serde_exact;
pub mod sim;
pub mod source;
pub mod systemd;
pub mod telemetry;
pub mod textfile;
pub mod union_find;
