//! The simulated camera rig: where the RGB camera hangs above the floor, its
//! intrinsics and lens, and how the ToF camera sits below it.
//!
//! Both lenses distort, each drawn per rig: the RGB lens with a sixth-order
//! term (k3), the ToF lens with all five of OpenCV's terms. The Helios2
//! delivers points, not pixels, so its lens shows only in which ray each
//! pixel samples; a calibration that assumes a pinhole ToF is wrong here
//! by millimetres, as it would be on a real camera.

use crate::calib::model::camera_matrix;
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
    /// How the ToF camera samples rays: pixel (u, v) sees along
    /// `tof.unproject((u, v))`.
    pub tof: Intrinsics,
    /// RGB camera frame to world (floor z = 0, z up).
    pub rgb_to_world: Isometry3<f64>,
    /// Lamp position in the world, near the cameras.
    pub lamp: Point3<f64>,
    /// The ToF lens' blur of the light on its pixels, Gaussian sigma in
    /// pixels (0: each pixel sees only its own footprint).
    pub tof_blur_px: f64,
}

impl Rig {
    /// A rig drawn from `rig_seed`: camera `height_m` above the floor, tilted
    /// 2-6 degrees, Triton-like lens, ToF 50-80 mm below with up to 1 degree
    /// of relative rotation.
    pub fn from_seed(rig_seed: u64, height_m: f64) -> Rig {
        let mut rng = ChaCha8Rng::seed_from_u64(rig_seed ^ 0x5249_4721);
        let f = rng.gen_range(1700.0..1780.0);
        // Drawn in this order (cx, fy, cy): the rigs of older builds.
        let cx = 1024.0 + rng.gen_range(-12.0..12.0);
        let fy = f * rng.gen_range(0.998..1.002);
        let k = camera_matrix(f, fy, cx, 768.0 + rng.gen_range(-12.0..12.0));
        let dist = Distortion::from_array([
            rng.gen_range(-0.15..-0.08),
            rng.gen_range(0.02..0.08),
            rng.gen_range(-0.0005..0.0005),
            rng.gen_range(-0.0005..0.0005),
            0.0,
        ]);
        let mut dist = dist;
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
        let mut calibration = Calibration {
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
        let lamp = Point3::new(
            rng.gen_range(-0.6..0.6),
            rng.gen_range(0.3..0.7),
            height_m - 0.1,
        );
        // Drawn last, so the rest of a rig stays what older builds drew.
        dist.k3 = rng.gen_range(-0.02..0.02);
        calibration.rgb.dist = dist;
        let tof_f = 320.0 / (tof_hfov / 2.0).tan() * rng.gen_range(0.99..1.01);
        let tof_cx = 319.5 + rng.gen_range(-4.0..4.0);
        let tof_fy = tof_f * rng.gen_range(0.998..1.002);
        let tof_k = camera_matrix(tof_f, tof_fy, tof_cx, 239.5 + rng.gen_range(-4.0..4.0));
        let tof_dist = Distortion::from_array([
            rng.gen_range(-0.08..0.08),
            rng.gen_range(-0.04..0.04),
            rng.gen_range(-0.0015..0.0015),
            rng.gen_range(-0.0015..0.0015),
            rng.gen_range(-0.01..0.01),
        ]);
        // A wide-angle lens on 10 um pixels, at 850 nm: a spot about a
        // pixel across, the sensor's crosstalk included.
        let tof_blur_px = rng.gen_range(0.3..0.6);
        Rig {
            calibration,
            tof: Intrinsics {
                k: tof_k,
                dist: tof_dist,
            },
            rgb_to_world,
            lamp,
            tof_blur_px,
        }
    }

    /// The rig's lamps when it has `n` (1-4): its own lamp, and the others
    /// on the walls around the winze, drawn from the rig: 1.5-4 m from the
    /// cameras in even turns with a jitter, 0.2-2 m below them.
    /// More lamps light the floor from more sides, so each rock casts
    /// several paler shadows instead of one black one.
    pub fn lamps(&self, n: usize) -> Vec<Point3<f64>> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.lamp.x.to_bits() ^ 0x1A4D_5000);
        let cam = self.rgb_to_world.translation.vector;
        let first = (self.lamp.y - cam.y).atan2(self.lamp.x - cam.x);
        let mut lamps = vec![self.lamp];
        for k in 1..n.max(1) {
            let turn =
                first + k as f64 * std::f64::consts::TAU / n as f64 + rng.gen_range(-0.4..0.4);
            let r = rng.gen_range(1.5..4.0);
            lamps.push(Point3::new(
                cam.x + r * turn.cos(),
                cam.y + r * turn.sin(),
                cam.z - rng.gen_range(0.2..2.0),
            ));
        }
        lamps
    }

    /// The same rig with the RGB lens's k3 at zero, as older builds drew it.
    pub fn without_rgb_k3(mut self) -> Rig {
        self.calibration.rgb.dist.k3 = 0.0;
        self
    }

    /// The same rig with an undistorted ToF lens centred on the sensor, as
    /// older builds rendered it: to show what the lens costs.
    pub fn with_pinhole_tof(mut self) -> Rig {
        let f = 320.0 / (69.0f64.to_radians() / 2.0).tan();
        let fy = 240.0 / (51.0f64.to_radians() / 2.0).tan();
        self.tof = Intrinsics {
            k: camera_matrix(f, fy, 319.5, 239.5),
            dist: Distortion::default(),
        };
        self
    }

    /// The ToF pixel a point in the ToF frame falls on, if in front.
    pub fn tof_pixel(&self, p: &Point3<f64>) -> Option<nalgebra::Point2<f64>> {
        self.tof.project(p)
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
