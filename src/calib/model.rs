//! Pure camera geometry: pinhole projection with OpenCV's radial/tangential
//! distortion (k1, k2, p1, p2, k3) and the ToF-to-RGB rigid transform.

use nalgebra::{
    Isometry3, Matrix3, Point2, Point3, Rotation3, Translation3, UnitQuaternion, Vector2,
};

/// OpenCV's distortion coefficients `[k1, k2, p1, p2, k3]`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Distortion {
    pub k1: f64,
    pub k2: f64,
    pub p1: f64,
    pub p2: f64,
    pub k3: f64,
}

impl Distortion {
    pub fn from_array(d: [f64; 5]) -> Self {
        Distortion {
            k1: d[0],
            k2: d[1],
            p1: d[2],
            p2: d[3],
            k3: d[4],
        }
    }
    pub fn to_array(self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// Distorts normalised image coordinates (x/z, y/z).
    pub fn distort(&self, n: Vector2<f64>) -> Vector2<f64> {
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        Vector2::new(
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// Inverts `distort` by fixed-point iteration (as OpenCV's
    /// undistortPoints does); converges for the mild lenses of a C-mount.
    pub fn undistort(&self, d: Vector2<f64>) -> Vector2<f64> {
        let mut n = d;
        for _ in 0..20 {
            let err = self.distort(n) - d;
            n -= err;
            if err.norm_squared() < 1e-24 {
                break;
            }
        }
        n
    }
}

/// Where the area centroid of a circle (centre `centre`, radius `r`, in
/// the plane spanned by the unit vectors `u`, `v`) lands in an image,
/// minus where its centre lands. A blob's grey centroid measures the first;
/// the board's geometry is about the second. `project` maps camera-frame
/// points to pixels (a point it cannot map lands far away).
pub fn circle_centroid_bias(
    project: &dyn Fn(&Point3<f64>) -> Point2<f64>,
    centre: &Point3<f64>,
    u: &nalgebra::Vector3<f64>,
    v: &nalgebra::Vector3<f64>,
    r: f64,
) -> Vector2<f64> {
    const N: usize = 48;
    let pts: Vec<Point2<f64>> = (0..N)
        .map(|i| {
            let a = i as f64 / N as f64 * std::f64::consts::TAU;
            project(&(centre + (u * a.cos() + v * a.sin()) * r))
        })
        .collect();
    let (mut area, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for i in 0..N {
        let (p, q) = (pts[i], pts[(i + 1) % N]);
        let c = p.x * q.y - q.x * p.y;
        area += c;
        cx += (p.x + q.x) * c;
        cy += (p.y + q.y) * c;
    }
    if area.abs() < 1e-12 {
        return Vector2::zeros();
    }
    Point2::new(cx / (3.0 * area), cy / (3.0 * area)) - project(centre)
}

/// The camera matrix of focal lengths and principal point, zero skew.
pub fn camera_matrix(fx: f64, fy: f64, cx: f64, cy: f64) -> Matrix3<f64> {
    Matrix3::new(fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0)
}

/// Pinhole intrinsics `K` with distortion, for an image of known size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    pub k: Matrix3<f64>,
    pub dist: Distortion,
}

impl Intrinsics {
    /// The Helios2's factory lens as a recording or the camera reports it,
    /// when it has the focal length and centre (distortion zero where not
    /// recorded).
    pub fn factory(tof: &crate::meta::TofMeta) -> Option<Intrinsics> {
        let (f, c) = tof.calib_focal_length_px.zip(tof.calib_optical_center_px)?;
        Some(Intrinsics {
            k: camera_matrix(f[0], f[1], c[0], c[1]),
            dist: Distortion::from_array(tof.calib_lens_distortion.unwrap_or_default()),
        })
    }

    /// Pixel of a point in the camera frame, or `None` behind the camera.
    pub fn project(&self, p: &Point3<f64>) -> Option<Point2<f64>> {
        if p.z <= 1e-9 {
            return None;
        }
        let d = self.dist.distort(Vector2::new(p.x / p.z, p.y / p.z));
        Some(Point2::new(
            self.k[(0, 0)] * d.x + self.k[(0, 1)] * d.y + self.k[(0, 2)],
            self.k[(1, 1)] * d.y + self.k[(1, 2)],
        ))
    }

    /// Normalised, undistorted ray direction (x/z, y/z) through a pixel.
    pub fn unproject(&self, px: &Point2<f64>) -> Vector2<f64> {
        let (fx, fy, s) = (self.k[(0, 0)], self.k[(1, 1)], self.k[(0, 1)]);
        let y = (px.y - self.k[(1, 2)]) / fy;
        let x = (px.x - self.k[(0, 2)] - s * y) / fx;
        self.dist.undistort(Vector2::new(x, y))
    }
}

/// The calibrated rig: RGB intrinsics and `X_rgb = R * X_tof + t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Calibration {
    pub rgb: Intrinsics,
    /// ToF frame to RGB camera frame, translation in metres.
    pub tof_to_rgb: Isometry3<f64>,
    /// RGB image size the intrinsics belong to, when known.
    pub image_size: Option<(u32, u32)>,
}

impl Calibration {
    pub fn new(
        k: Matrix3<f64>,
        dist: [f64; 5],
        r: Rotation3<f64>,
        t_m: nalgebra::Vector3<f64>,
    ) -> Self {
        Calibration {
            rgb: Intrinsics {
                k,
                dist: Distortion::from_array(dist),
            },
            tof_to_rgb: Isometry3::from_parts(
                Translation3::from(t_m),
                UnitQuaternion::from_rotation_matrix(&r),
            ),
            image_size: None,
        }
    }

    pub fn to_rgb(&self, p_tof: &Point3<f64>) -> Point3<f64> {
        self.tof_to_rgb * p_tof
    }

    /// Every valid point of a ToF cloud in the RGB frame, in pixel order;
    /// with the rotation as a matrix and rows in parallel (300k points a frame).
    pub fn points_to_rgb(&self, cloud: &crate::frame::TofCloud) -> Vec<Point3<f64>> {
        use rayon::prelude::*;
        let r = self.tof_to_rgb.rotation.to_rotation_matrix().into_inner();
        let t = self.tof_to_rgb.translation.vector;
        cloud
            .points
            .par_iter()
            .filter_map(|p| p.map(|p| Point3::from(r * p.cast::<f64>().coords + t)))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undistort_inverts_distort() {
        let d = Distortion::from_array([-0.12, 0.05, 0.0002, -0.0001, 0.001]);
        for &(x, y) in &[(0.0, 0.0), (0.3, -0.2), (-0.55, 0.4), (0.6, 0.45)] {
            let n = Vector2::new(x, y);
            let back = d.undistort(d.distort(n));
            assert!((back - n).norm() < 1e-9, "{n:?} -> {back:?}");
        }
    }

    #[test]
    fn project_and_unproject_agree() {
        let k = Matrix3::new(1740.0, 0.0, 1024.0, 0.0, 1740.0, 768.0, 0.0, 0.0, 1.0);
        let intr = Intrinsics {
            k,
            dist: Distortion::from_array([-0.12, 0.05, 0.0002, -0.0001, 0.0]),
        };
        let p = Point3::new(0.8, -0.5, 4.2);
        let px = intr.project(&p).unwrap();
        let ray = intr.unproject(&px);
        assert!((ray - Vector2::new(p.x / p.z, p.y / p.z)).norm() < 1e-9);
        assert!(intr.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
    }
}
