//! The calibration board: a plate with a grid of circles (symmetric or
//! asymmetric, OpenCV's layout), held at random poses in front of the rig
//! above an empty winze floor.
//!
//! Board frame: origin at the first circle's centre, x along a row, y down
//! the rows, z into the board (the cameras see its -z face). Circle (row i,
//! column j) sits at (j s, i s) for "circles" and ((2j + i mod 2) s, i s) for
//! "acircles", as OpenCV numbers them.

use super::render::{Hit, Surface};
use super::rig::{Rig, RGB_SIZE};
use super::world::World;
use nalgebra::{
    Isometry3, Point2, Point3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoardKind {
    Circles,
    Acircles,
}

impl BoardKind {
    pub fn name(self) -> &'static str {
        match self {
            BoardKind::Circles => "circles",
            BoardKind::Acircles => "acircles",
        }
    }
}

#[derive(Clone, Debug)]
pub struct Board {
    pub kind: BoardKind,
    pub cols: u32,
    pub rows: u32,
    pub spacing_m: f64,
    pub diameter_m: f64,
    /// White border around the outermost circles.
    pub margin_m: f64,
}

const WHITE: f32 = 0.8;
const BLACK: f32 = 0.05;

impl Board {
    /// The boards the simulator offers: 7x5 at 60 mm, or 4x11 asymmetric at 40 mm.
    pub fn standard(kind: BoardKind) -> Board {
        match kind {
            BoardKind::Circles => Board {
                kind,
                cols: 7,
                rows: 5,
                spacing_m: 0.060,
                diameter_m: 0.030,
                margin_m: 0.050,
            },
            BoardKind::Acircles => Board {
                kind,
                cols: 4,
                rows: 11,
                spacing_m: 0.040,
                diameter_m: 0.030,
                margin_m: 0.050,
            },
        }
    }

    /// Circle centres in the board frame, in OpenCV's order (row by row).
    pub fn centres(&self) -> Vec<Point2<f64>> {
        let s = self.spacing_m;
        (0..self.rows)
            .flat_map(|i| {
                (0..self.cols).map(move |j| match self.kind {
                    BoardKind::Circles => Point2::new(j as f64 * s, i as f64 * s),
                    BoardKind::Acircles => Point2::new((2 * j + i % 2) as f64 * s, i as f64 * s),
                })
            })
            .collect()
    }

    /// The plate rectangle in the board frame: (min, max).
    pub fn plate(&self) -> (Point2<f64>, Point2<f64>) {
        let c = self.centres();
        let (lo, hi) = c.iter().fold(
            (
                Point2::new(f64::INFINITY, f64::INFINITY),
                Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
            ),
            |(lo, hi), p| {
                (
                    Point2::new(lo.x.min(p.x), lo.y.min(p.y)),
                    Point2::new(hi.x.max(p.x), hi.y.max(p.y)),
                )
            },
        );
        let m = self.margin_m + self.diameter_m / 2.0;
        (
            Point2::new(lo.x - m, lo.y - m),
            Point2::new(hi.x + m, hi.y + m),
        )
    }

    /// Distance from a board point to the nearest circle's edge (< 0 inside).
    fn circle_distance(&self, q: Point2<f64>) -> f64 {
        let s = self.spacing_m;
        let i0 = (q.y / s).round() as i64;
        let mut best = f64::INFINITY;
        for i in (i0 - 1).max(0)..=(i0 + 1).min(self.rows as i64 - 1) {
            let shift = if self.kind == BoardKind::Acircles {
                (i % 2) as f64
            } else {
                0.0
            };
            let step = if self.kind == BoardKind::Acircles {
                2.0
            } else {
                1.0
            };
            let j0 = ((q.x / s - shift) / step).round() as i64;
            for j in (j0 - 1).max(0)..=(j0 + 1).min(self.cols as i64 - 1) {
                let c = Point2::new((j as f64 * step + shift) * s, i as f64 * s);
                best = best.min((q - c).norm());
            }
        }
        best - self.diameter_m / 2.0
    }

    /// The share of a pixel's footprint around board point `q` that the
    /// circles cover, for a ray along `along` (board frame) whose pixel is
    /// `side` metres wide across the ray. The footprint is the pixel's
    /// square laid on the tilted board: stretched by 1 / cos along the
    /// tilt. A pixel integrates the light over its area; one sample with a
    /// coverage ramp across the circle's edge (what this was) is exact only
    /// for a straight edge: on ToF circles 1-4 px in radius it gave them
    /// 9% too much area and centre errors the same in every noise draw
    /// (docs/performance.md, "A ToF pixel that integrates over its area").
    fn covered(&self, q: Point2<f64>, along: Vector3<f64>, side: f64) -> f64 {
        const N: usize = 4;
        let cos = (along.z.abs() / along.norm()).max(0.2);
        let tilt = Vector2::new(along.x, along.y);
        let e_t = if tilt.norm() > 1e-12 {
            tilt.normalize()
        } else {
            Vector2::x()
        };
        let e_p = Vector2::new(-e_t.y, e_t.x);
        let (len_t, len_p) = (side / cos, side);
        // Each of the N x N sub-squares by a ramp over its own width, so
        // the share is smooth in the position, not steps of 1 / N^2.
        let ramp = (len_t * len_p).sqrt() / N as f64;
        let mut sum = 0.0;
        for i in 0..N {
            for j in 0..N {
                let (a, b) = (
                    (i as f64 + 0.5) / N as f64 - 0.5,
                    (j as f64 + 0.5) / N as f64 - 0.5,
                );
                let p = q + e_t * (a * len_t) + e_p * (b * len_p);
                sum += (0.5 - self.circle_distance(p) / ramp).clamp(0.0, 1.0);
            }
        }
        sum / (N * N) as f64
    }
}

/// A board at a pose in front of the rig, over an empty floor.
pub struct BoardScene<'a> {
    pub board: &'a Board,
    /// Board frame to world.
    pub pose_world: Isometry3<f64>,
    pub floor: &'a World,
}

impl BoardScene<'_> {
    fn board_hit(&self, origin: Point3<f64>, dir: Vector3<f64>) -> Option<(f64, Point2<f64>)> {
        let inv = self.pose_world.inverse();
        let o = inv * origin;
        let d = inv * dir;
        if d.z.abs() < 1e-9 {
            return None;
        }
        let t = -o.z / d.z;
        if t <= 0.0 {
            return None;
        }
        let q = o + d * t;
        let (lo, hi) = self.board.plate();
        (q.x >= lo.x && q.x <= hi.x && q.y >= lo.y && q.y <= hi.y)
            .then_some((t, Point2::new(q.x, q.y)))
    }
}

impl Surface for BoardScene<'_> {
    fn hit(&self, origin: Point3<f64>, dir: Vector3<f64>, pixel_rad: f64) -> Option<Hit> {
        if let Some((t, q)) = self.board_hit(origin, dir) {
            let normal = self.pose_world.rotation * -Vector3::z();
            let along = self.pose_world.inverse_transform_vector(&dir);
            let cover = self.board.covered(q, along, t * pixel_rad) as f32;
            let a = WHITE * (1.0 - cover) + BLACK * cover;
            return Some(Hit {
                p: origin + dir * t,
                normal,
                albedo: [a, a, a],
                occlusion: 1.0,
                id: 0,
                range_noise: 1.0 + 3.0 * cover as f64,
                sheen: 0.0,
            });
        }
        self.floor.hit(origin, dir, pixel_rad)
    }

    fn lit(&self, p: Point3<f64>, lamp: Point3<f64>) -> bool {
        let d = (lamp - p).normalize();
        match self.board_hit(p + d * 1e-4, d) {
            Some((t, _)) if t < (lamp - p).norm() - 1e-3 && t > 1e-3 => false,
            _ => self.floor.lit(p, lamp),
        }
    }
}

/// A random board pose (board frame to RGB frame) `distance_m` away with
/// the whole plate inside both the RGB and the ToF image, tilted up to 35
/// degrees.
pub fn random_pose(
    board: &Board,
    rig: &Rig,
    distance_m: std::ops::Range<f64>,
    rng: &mut ChaCha8Rng,
) -> Isometry3<f64> {
    let (lo, hi) = board.plate();
    let centre = Vector3::new((lo.x + hi.x) / 2.0, (lo.y + hi.y) / 2.0, 0.0);
    let corners = [
        Point3::new(lo.x, lo.y, 0.0),
        Point3::new(hi.x, lo.y, 0.0),
        Point3::new(lo.x, hi.y, 0.0),
        Point3::new(hi.x, hi.y, 0.0),
    ];
    loop {
        let z = rng.gen_range(distance_m.clone());
        let tilt = Rotation3::from_euler_angles(
            rng.gen_range(-35f64..35.0).to_radians(),
            rng.gen_range(-35f64..35.0).to_radians(),
            rng.gen_range(-20f64..20.0).to_radians(),
        );
        let (w, h) = (RGB_SIZE.0 as f64, RGB_SIZE.1 as f64);
        // Over the whole view, corners included, as calibration practice
        // asks: boards kept to the middle half leave the principal point
        // and the distortion to one pixel of uncertainty.
        let px = Point2::new(rng.gen_range(0.1..0.9) * w, rng.gen_range(0.1..0.9) * h);
        let ray = rig.calibration.rgb.unproject(&px);
        let target = Vector3::new(ray.x, ray.y, 1.0) * z;
        // Place the plate's centre on the chosen ray at depth z.
        let t = target - tilt * centre;
        let pose = Isometry3::from_parts(
            Translation3::from(t),
            UnitQuaternion::from_rotation_matrix(&tilt),
        );
        let rgb_to_tof = rig.calibration.tof_to_rgb.inverse();
        let in_tof = corners.iter().all(|c| {
            rig.tof_pixel(&(rgb_to_tof * (pose * c))).is_some_and(|p| {
                p.x > 2.0
                    && p.y > 2.0
                    && p.x < super::rig::TOF_SIZE.0 as f64 - 3.0
                    && p.y < super::rig::TOF_SIZE.1 as f64 - 3.0
            })
        });
        let inside = in_tof
            && corners.iter().all(|c| {
                rig.calibration
                    .rgb
                    .project(&(pose * c))
                    .is_some_and(|p| p.x > 20.0 && p.y > 20.0 && p.x < w - 20.0 && p.y < h - 20.0)
            });
        if inside {
            return pose;
        }
    }
}

/// How far from the cameras boards are held: a technician's 1.5-5 m.
pub const DISTANCE_M: std::ops::Range<f64> = 1.5..5.0;

/// Seeded poses for `views` views, `distance_m` away.
pub fn poses(
    board: &Board,
    rig: &Rig,
    views: usize,
    distance_m: std::ops::Range<f64>,
    seed: u64,
) -> Vec<Isometry3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xB0A2D);
    (0..views)
        .map(|_| random_pose(board, rig, distance_m.clone(), &mut rng))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The old renderer's share: one sample, a ramp one footprint wide
    /// across the circle's edge.
    fn ramp_share(board: &Board, q: Point2<f64>, side: f64) -> f64 {
        (0.5 - board.circle_distance(q) / side).clamp(0.0, 1.0)
    }

    /// Sum of a share over the pixels of a square lattice of pitch `side`
    /// (board metres) offset by `(ox, oy)` pixels, within half the board's
    /// spacing of circle 0: that circle's imaged area, in board square
    /// metres.
    fn imaged_area(share: impl Fn(Point2<f64>) -> f64, side: f64, (ox, oy): (f64, f64)) -> f64 {
        let reach = Board::standard(BoardKind::Circles).spacing_m / 2.0;
        let n = (reach / side).ceil() as i32 + 1;
        let mut sum = 0.0;
        for i in -n..=n {
            for j in -n..=n {
                let q = Point2::new((i as f64 + ox) * side, (j as f64 + oy) * side);
                if q.coords.norm() < reach {
                    sum += share(q);
                }
            }
        }
        sum * side * side
    }

    #[test]
    fn a_pixel_sees_the_share_of_its_area_a_small_circle_covers() {
        let board = Board::standard(BoardKind::Circles);
        let r = board.diameter_m / 2.0;
        let area = std::f64::consts::PI * r * r;
        let face_on = Vector3::z();
        let (mut worst_area, mut worst_ramp) = (0.0f64, 0.0f64);
        // Circles 1.2 to 4 px in radius, at sub-pixel offsets.
        for radius_px in [1.2, 1.6, 2.3, 4.0] {
            let side = r / radius_px;
            for off in [(0.0, 0.0), (0.5, 0.5), (0.25, 0.1), (0.37, 0.81)] {
                let a = imaged_area(|q| board.covered(q, face_on, side), side, off);
                let b = imaged_area(|q| ramp_share(&board, q, side), side, off);
                worst_area = worst_area.max((a / area - 1.0).abs());
                worst_ramp = worst_ramp.max((b / area - 1.0).abs());
            }
        }
        // 1.2% at worst (a 1.2 px circle), where one sample missed by 9%.
        assert!(
            worst_area < 0.02,
            "area sampling misses the area by {worst_area}"
        );
        assert!(
            worst_ramp > 0.05,
            "the one-sample ramp was near exact: {worst_ramp}"
        );
        // Inside and outside a circle, wholly.
        assert_eq!(board.covered(Point2::origin(), face_on, r / 4.0), 1.0);
        assert_eq!(board.covered(Point2::new(0.03, 0.0), face_on, r / 4.0), 0.0);
    }

    #[test]
    fn a_tilted_board_stretches_the_footprint_along_the_tilt() {
        let board = Board::standard(BoardKind::Circles);
        let r = board.diameter_m / 2.0;
        // 60 degrees off the normal, tilted about the board's y axis: the
        // footprint is twice as long in x as in y.
        let ray = Vector3::new(60f64.to_radians().sin(), 0.0, 60f64.to_radians().cos());
        let side = r / 4.0;
        // A pixel centred half a footprint outside the rim: covered in x
        // (its half towards the circle), not in y.
        let along_x = board.covered(Point2::new(r + side * 0.5, 0.0), ray, side);
        let along_y = board.covered(Point2::new(0.0, r + side * 0.5), ray, side);
        assert!(along_x > 0.15 && along_y < 0.05, "x {along_x}, y {along_y}");
    }
}
