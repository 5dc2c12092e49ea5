//! The synthetic winze: a world of floor, ore and piles with exact ground
//! truth, rendered as the Triton and the Helios2 would see it.
//!
//! Everything is deterministic from seeds (ChaCha8, value-stable across
//! platforms), so the same command writes the same bytes. `rig` fixes the
//! cameras, `world` builds the heightfield scene and its truth, `render`
//! ray-marches it into an RGB image, a ToF frame and a truth label image.

pub mod board;
pub mod dust;
pub mod noise;
pub mod render;
pub mod rig;
pub mod world;

pub use render::{render_pair, RenderedPair};
pub use rig::Rig;
pub use world::{SceneParams, Shapes, World};

use crate::frame::TofScale;
use crate::recording::{
    CameraId, CameraSettings, RecordingMeta, RgbMeta, RgbPixelFormat, TofMeta, TruthFloor,
    TruthFrame, TruthInstance,
};

/// One simulated frame pair with its truth (instances and floor plane).
pub struct SimFrame {
    pub pair: RenderedPair,
    pub truth: TruthFrame,
}

/// The metadata of a simulated recording, Helios2 scale and offsets.
pub fn recording_meta(
    description: &str,
    pixel_format: RgbPixelFormat,
    rig_seed: u64,
) -> RecordingMeta {
    let s = TofScale::default();
    RecordingMeta {
        format: crate::recording::FORMAT.into(),
        description: description.into(),
        rgb: RgbMeta {
            camera: CameraId::new("TRI032S-CC", format!("SIM-RGB-{rig_seed}"), rig::RGB_SIZE),
            pixel_format,
            settings: CameraSettings::default(),
        },
        tof: TofMeta {
            camera: CameraId::new("HTP003S-001", format!("SIM-TOF-{rig_seed}"), rig::TOF_SIZE),
            pixel_format: "Coord3D_ABCY16".into(),
            scale_mm: s.scale_mm,
            offset_mm: s.offset_mm,
            invalid_raw: s.invalid_raw,
            calib_focal_length_px: None,
            calib_optical_center_px: None,
            calib_lens_distortion: None,
            operating_mode: None,
            settings: CameraSettings::default(),
        },
        board: None,
    }
}

/// Builds and renders frame `index` of a scene recording.
pub fn simulate_scene_frame(rig: &Rig, params: &SceneParams, seed: u64, index: u64) -> SimFrame {
    let frame_seed = seed.wrapping_mul(1_000_003).wrapping_add(index);
    let world = World::generate(frame_seed, params, rig);
    let look = render::Look {
        imaging: params.imaging,
        lamps: params.lamps,
        ..render::Look::plain(params.harsh_light, params.dust)
    };
    let pair = render_pair(&world, rig, look, &TofScale::default(), frame_seed);
    let world_to_rgb = rig.rgb_to_world.inverse();
    let present: std::collections::HashSet<u16> = pair.truth.pixels().map(|p| p.0[0]).collect();
    let instances = world
        .instances
        .iter()
        .filter(|i| present.contains(&i.id))
        .map(|i| {
            let c = world_to_rgb * i.centroid_world;
            TruthInstance {
                id: i.id as u32,
                class: i.class.name().into(),
                height_m: i.height_m,
                volume_m3: i.volume_m3,
                centroid_m: [c.x, c.y, c.z],
            }
        })
        .collect();
    let (n, d) = rig.floor_in_rgb();
    SimFrame {
        pair,
        truth: TruthFrame {
            instances,
            floor: Some(TruthFloor {
                normal: [n.x, n.y, n.z],
                d_m: d,
            }),
            board_pose: None,
        },
    }
}

/// One rendered view of the calibration board, with its true pose.
pub struct CalibrationView {
    pub pair: RenderedPair,
    /// Board frame to RGB frame.
    pub pose: nalgebra::Isometry3<f64>,
}

/// Renders view `index` of a calibration recording: the board at `pose`
/// above an empty floor.
pub fn simulate_calibration_view(
    rig: &Rig,
    board: &board::Board,
    pose: nalgebra::Isometry3<f64>,
    look: render::Look,
    seed: u64,
    index: u64,
) -> CalibrationView {
    let frame_seed = seed.wrapping_mul(1_000_003).wrapping_add(index);
    let params = SceneParams {
        ore: 0,
        piles: 0,
        ..SceneParams::default()
    };
    let floor = World::generate(frame_seed, &params, rig);
    let scene = board::BoardScene {
        board,
        pose_world: rig.rgb_to_world * pose,
        floor: &floor,
    };
    let pair = render_pair(&scene, rig, look, &TofScale::default(), frame_seed);
    CalibrationView { pair, pose }
}
