//! The simulated camera rig: where the RGB camera hangs above the floor, its
//! intrinsics and lens, and how the ToF camera sits below it.

use crate::calib::{Calibration, Distortion, Intrinsics};
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub const RGB_SIZE: (u32, u32) = (2048, 1536);
pub const TOF_SIZE: (u32, u32) = (640, 480);

#[derive(Clone, Debug)]
pub struct Rig {
    /// The true calibration: RGB intrinsics and ToF-to-RGB transform.
    pub calibration: Calibration,
    /// ToF pinhole (the Helios2 delivers points; this is how it samples rays).
    pub tof_fx: f64,
    pub tof_fy: f64,
    pub tof_cx: f64,
    pub tof_cy: f64,
    /// RGB camera frame to world (floor z = 0, z up).
    pub rgb_to_world: Isometry3<f64>,
    /// Lamp position in the world, near the cameras.
    pub lamp: Point3<f64>,
}

impl Rig {
    /// A rig drawn from `rig_seed`: camera `height_m` above the floor, tilted
    /// 2-6 degrees, Triton-like lens, ToF 50-80 mm below with up to 1 degree
    /// of relative rotation.
    pub fn from_seed(rig_seed: u64, height_m: f64) -> Rig {
        let mut rng = ChaCha8Rng::seed_from_u64(rig_seed ^ 0x5249_4721);
        let f = rng.gen_range(1700.0..1780.0);
        let k = Matrix3::new(
            f,
            0.0,
            1024.0 + rng.gen_range(-12.0..12.0),
            0.0,
            f * rng.gen_range(0.998..1.002),
            768.0 + rng.gen_range(-12.0..12.0),
            0.0,
            0.0,
            1.0,
        );
        let dist = Distortion::from_array([
            rng.gen_range(-0.15..-0.08),
            rng.gen_range(0.02..0.08),
            rng.gen_range(-0.0005..0.0005),
            rng.gen_range(-0.0005..0.0005),
            0.0,
        ]);
        let small = |rng: &mut ChaCha8Rng, deg: f64| rng.gen_range(-deg..deg).to_radians();
        let r_tof = Rotation3::from_euler_angles(
            small(&mut rng, 1.0),
            small(&mut rng, 1.0),
            small(&mut rng, 1.0),
        );
        let t_tof = Vector3::new(
            rng.gen_range(-0.005..0.005),
            rng.gen_range(0.050..0.080),
            rng.gen_range(-0.005..0.005),
        );
        let calibration = Calibration {
            rgb: Intrinsics { k, dist },
            tof_to_rgb: Isometry3::from_parts(
                Translation3::from(t_tof),
                UnitQuaternion::from_rotation_matrix(&r_tof),
            ),
            image_size: Some(RGB_SIZE),
        };
        // Looking straight down: camera x = world x, camera y = world -y,
        // camera z = world -z; then tilt about camera x and a little roll.
        let down = Rotation3::from_matrix_unchecked(Matrix3::new(
            1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0,
        ));
        let tilt = Rotation3::from_euler_angles(
            rng.gen_range(2.0f64..6.0).to_radians(),
            small(&mut rng, 2.0),
            small(&mut rng, 3.0),
        );
        let rot = down * tilt;
        let rgb_to_world = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, height_m),
            UnitQuaternion::from_rotation_matrix(&rot),
        );
        let tof_hfov: f64 = 69.0f64.to_radians();
        let tof_vfov: f64 = 51.0f64.to_radians();
        let lamp = Point3::new(
            rng.gen_range(-0.6..0.6),
            rng.gen_range(0.3..0.7),
            height_m - 0.1,
        );
        Rig {
            calibration,
            tof_fx: 320.0 / (tof_hfov / 2.0).tan(),
            tof_fy: 240.0 / (tof_vfov / 2.0).tan(),
            tof_cx: 319.5,
            tof_cy: 239.5,
            rgb_to_world,
            lamp,
        }
    }

    pub fn tof_to_world(&self) -> Isometry3<f64> {
        self.rgb_to_world * self.calibration.tof_to_rgb
    }

    /// The floor plane in the RGB frame: unit normal towards the cameras and
    /// d, so that height(X) = n . X + d.
    pub fn floor_in_rgb(&self) -> (Vector3<f64>, f64) {
        let n = self.rgb_to_world.rotation.inverse() * Vector3::z();
        (n, self.rgb_to_world.translation.vector.z)
    }
}
