//! 3D measurements of one rock's point-cloud fragment against the floor.
//!
//! Volume: the fragment is binned into `COLUMN_M` columns on the floor plane;
//! each column holds the solid from the floor up to its highest point (the
//! occluded underside is filled down to the floor, as a rock on the floor
//! is), and half of the shadow behind each point, seen from the cameras at
//! the RGB frame's origin, is taken as rock (the hidden flank lies between
//! a vertical drop and the grazing ray). Centroid: of that solid. Extent:
//! the principal axes of the columns that were seen, on the floor, plus the
//! height. Crack point: straight above the centroid on the
//! top surface, at the median height of the points within `CRACK_RADIUS_M`
//! of that vertical; its normal is the fragment's local plane there.

use crate::cloud::Plane;
use nalgebra::{Matrix2, Point3, SymmetricEigen, Vector2, Vector3};

pub const COLUMN_M: f64 = 0.02;
pub const CRACK_RADIUS_M: f64 = 0.04;
/// Share of each point's shadow (away from the cameras) taken as rock.
pub const SHADOW_FILL: f64 = 0.5;
/// Points this far above the `height_percentile` top are outliers (airborne
/// dust in front of the rock) and add no column.
pub const OUTLIER_M: f64 = 0.02;
const NORMAL_RADIUS_M: f64 = 0.10;

#[derive(Clone, Debug, PartialEq)]
pub struct Fragment {
    pub height_m: f64,
    pub centroid_m: [f64; 3],
    pub size_m: [f64; 3],
    pub volume_m3: f64,
    pub crack_point_m: [f64; 3],
    pub crack_normal: [f64; 3],
}

/// `x.floor() as i64` inline: the shadow fill takes a floor per step, and
/// without SSE4.1 `f64::floor` is a libm call.
#[inline]
fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    t - ((t as f64) > x) as i64
}

fn percentile(values: &mut [f64], pct: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let k = ((pct / 100.0) * (values.len() - 1) as f64).round() as usize;
    let (_, v, _) = values.select_nth_unstable_by(k.min(values.len() - 1), |a, b| a.total_cmp(b));
    *v
}

/// Points (RGB frame) on the floor's coordinates: where along the floor,
/// and how high above it.
pub fn floor_coords(points: &[Point3<f64>], floor: &Plane) -> Vec<(Vector2<f64>, f64)> {
    points.iter().map(to_floor(floor)).collect()
}

/// The map from a point (RGB frame) to the floor's coordinates.
pub fn to_floor(floor: &Plane) -> impl Fn(&Point3<f64>) -> (Vector2<f64>, f64) + '_ {
    let f = FloorFrame::of(floor);
    move |p| {
        let v = p.coords - f.origin;
        (Vector2::new(v.dot(&f.e1), v.dot(&f.e2)), floor.height(p))
    }
}

impl Fragment {
    /// Measures a non-empty fragment (points in the RGB frame, metres).
    pub fn measure(points: &[Point3<f64>], floor: &Plane, height_percentile: f64) -> Fragment {
        let frame = FloorFrame::of(floor);
        let local = floor_coords(points, floor);
        let mut hs: Vec<f64> = local.iter().map(|l| l.1).collect();
        let height = percentile(&mut hs, height_percentile).max(0.0);
        let shadows = shadows(points, &local, &frame, height);
        let (vol, moment, centres) = solid(&local, &shadows, &frame, height);
        let centroid = if vol > 0.0 {
            moment / vol
        } else {
            points.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / points.len() as f64
        };
        let (l1, l2) = footprint(&centres);
        let (crack, normal) = crack_point(points, &local, &frame, &centroid);
        Fragment {
            height_m: height,
            centroid_m: centroid.into(),
            size_m: [l1.max(l2), l1.min(l2), height],
            volume_m3: vol,
            crack_point_m: crack.into(),
            crack_normal: normal.into(),
        }
    }
}

/// The floor's own coordinates: an origin on it (below the camera), two
/// axes along it and its normal.
struct FloorFrame {
    origin: Vector3<f64>,
    e1: Vector3<f64>,
    e2: Vector3<f64>,
    n: Vector3<f64>,
}

impl FloorFrame {
    fn of(floor: &Plane) -> FloorFrame {
        let (e1, e2) = crate::plane::axes(&floor.normal);
        FloorFrame {
            origin: -floor.normal * floor.d,
            e1,
            e2,
            n: floor.normal,
        }
    }

    /// The point (RGB frame) at `ab` along the floor, `h` above it.
    fn point(&self, ab: Vector2<f64>, h: f64) -> Vector3<f64> {
        self.origin + self.e1 * ab.x + self.e2 * ab.y + self.n * h
    }
}

/// Points far above the fragment's top (dust) add no column.
fn kept(h: f64, height: f64) -> bool {
    h <= height + OUTLIER_M
}

/// The column a floor position falls in.
fn column_key(ab: Vector2<f64>) -> (i64, i64) {
    (floor_i64(ab.x / COLUMN_M), floor_i64(ab.y / COLUMN_M))
}

/// The centre of a column, on the floor.
fn column_centre((i, j): (i64, i64)) -> Vector2<f64> {
    Vector2::new((i as f64 + 0.5) * COLUMN_M, (j as f64 + 0.5) * COLUMN_M)
}

/// The hidden side: behind each point, away from the cameras, lies its
/// shadow, where the rock's flank is somewhere between a vertical drop
/// (nothing filled) and the grazing ray (all of it). Per point: the
/// shadow's direction along the floor, the floor distance the ray covers
/// per metre it falls, and how far the filled half reaches.
fn shadows(
    points: &[Point3<f64>],
    local: &[(Vector2<f64>, f64)],
    frame: &FloorFrame,
    height: f64,
) -> Vec<Option<(Vector2<f64>, f64, f64)>> {
    points
        .iter()
        .zip(local)
        .map(|(p, (_, h))| {
            let d = p.coords.normalize();
            let fall = -d.dot(&frame.n);
            let dab = Vector2::new(d.dot(&frame.e1), d.dot(&frame.e2));
            if fall <= 1e-6 || *h <= 0.0 || !kept(*h, height) || dab.norm() < 1e-9 {
                return None;
            }
            let run = dab.norm() / fall;
            Some((dab / dab.norm(), run, h.min(height) * run * SHADOW_FILL))
        })
        .collect()
}

/// The solid: columns on a dense grid over the fragment and its shadow,
/// each from the floor up to its highest point; half of each shadow is
/// filled under the ray (where something was seen it is above the ray, so
/// only hidden columns change). Its volume, first moment and the centres
/// of the columns that were seen (the footprint, without the shadow).
/// Walked in index order so that the float sums come out the same on
/// every run.
fn solid(
    local: &[(Vector2<f64>, f64)],
    shadows: &[Option<(Vector2<f64>, f64, f64)>],
    frame: &FloorFrame,
    height: f64,
) -> (f64, Vector3<f64>, Vec<Vector2<f64>>) {
    let reach = shadows.iter().flatten().map(|s| s.2).fold(0.0, f64::max);
    let margin = (reach / COLUMN_M).ceil() as i64 + 1;
    let (mut lo, mut hi) = ((i64::MAX, i64::MAX), (i64::MIN, i64::MIN));
    for (ab, h) in local {
        if kept(*h, height) {
            let k = column_key(*ab);
            lo = (lo.0.min(k.0), lo.1.min(k.1));
            hi = (hi.0.max(k.0), hi.1.max(k.1));
        }
    }
    let (mut vol, mut moment) = (0.0, Vector3::zeros());
    let mut centres: Vec<Vector2<f64>> = Vec::new();
    if lo.0 > hi.0 {
        return (vol, moment, centres);
    }
    let (i0, j0) = (lo.0 - margin, lo.1 - margin);
    let (ni, nj) = (
        (hi.0 - lo.0 + 1 + 2 * margin) as usize,
        (hi.1 - lo.1 + 1 + 2 * margin) as usize,
    );
    let at = |k: (i64, i64)| (k.0 - i0) as usize * nj + (k.1 - j0) as usize;
    let key_of = |k: usize| (i0 + (k / nj) as i64, j0 + (k % nj) as i64);
    let mut column = vec![f64::NAN; ni * nj];
    let raise = |c: &mut f64, v: f64| *c = if c.is_nan() { v } else { c.max(v) };
    for (ab, h) in local {
        if kept(*h, height) {
            raise(&mut column[at(column_key(*ab))], h.clamp(0.0, height));
        }
    }
    for (k, c) in column.iter().enumerate() {
        if !c.is_nan() {
            centres.push(column_centre(key_of(k)));
        }
    }
    for ((ab, h), s) in local.iter().zip(shadows) {
        let Some((dir, run, reach)) = *s else {
            continue;
        };
        let h = h.min(height);
        let steps = (reach / (COLUMN_M * 0.5)).ceil() as usize;
        for k in 1..=steps {
            let d = reach * k as f64 / steps as f64;
            raise(&mut column[at(column_key(ab + dir * d))], h - d / run);
        }
    }
    let area = COLUMN_M * COLUMN_M;
    for (k, &h) in column.iter().enumerate() {
        if h.is_nan() {
            continue;
        }
        let v = h * area;
        vol += v;
        moment += frame.point(column_centre(key_of(k)), h / 2.0) * v;
    }
    (vol, moment, centres)
}

/// Length and width of a footprint: its extent along its principal axes
/// on the floor, at least one column each.
fn footprint(centres: &[Vector2<f64>]) -> (f64, f64) {
    let mean = centres.iter().fold(Vector2::zeros(), |a, c| a + c) / centres.len().max(1) as f64;
    let cov = centres.iter().fold(Matrix2::zeros(), |a, c| {
        let d = c - mean;
        a + d * d.transpose()
    });
    let eig = SymmetricEigen::new(cov);
    let major: Vector2<f64> = if eig.eigenvalues[0] >= eig.eigenvalues[1] {
        eig.eigenvectors.column(0).into_owned()
    } else {
        eig.eigenvectors.column(1).into_owned()
    };
    let minor = Vector2::new(-major.y, major.x);
    let extent = |axis: &Vector2<f64>| {
        let (lo, hi) = centres
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), c| {
                let t = c.dot(axis);
                (lo.min(t), hi.max(t))
            });
        (hi - lo + COLUMN_M).max(COLUMN_M)
    };
    (extent(&major), extent(&minor))
}

/// The crack point straight above the centroid, at the median height of
/// the points within `CRACK_RADIUS_M` of that vertical (the nearest point
/// where none is, a hole in the ToF data), and the surface's normal there.
fn crack_point(
    points: &[Point3<f64>],
    local: &[(Vector2<f64>, f64)],
    frame: &FloorFrame,
    centroid: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let cv = centroid - frame.origin;
    let c_ab = Vector2::new(cv.dot(&frame.e1), cv.dot(&frame.e2));
    let near = |r: f64| -> Vec<usize> {
        (0..local.len())
            .filter(|&i| (local[i].0 - c_ab).norm() <= r)
            .collect()
    };
    let mut around = near(CRACK_RADIUS_M);
    if around.is_empty() {
        let best = (0..local.len())
            .min_by(|&a, &b| {
                (local[a].0 - c_ab)
                    .norm()
                    .total_cmp(&(local[b].0 - c_ab).norm())
            })
            .unwrap_or(0);
        around = vec![best];
    }
    let mut top: Vec<f64> = around.iter().map(|&i| local[i].1).collect();
    let h_top = percentile(&mut top, 50.0);
    let crack = frame.point(c_ab, h_top);
    let neighbourhood: Vec<Vector3<f64>> = near(NORMAL_RADIUS_M)
        .iter()
        .map(|&i| points[i].coords)
        .collect();
    let n = frame.n;
    let normal = local_normal(&neighbourhood)
        .map(|m| if m.dot(&n) < 0.0 { -m } else { m })
        .unwrap_or(n);
    (crack, normal)
}

fn local_normal(pts: &[Vector3<f64>]) -> Option<Vector3<f64>> {
    crate::plane::smallest_axis(pts.iter().copied()).map(|(n, _)| n)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The floor z = 5 seen from above: height = 5 - z, normal (0, 0, -1).
    fn floor() -> Plane {
        Plane {
            normal: Vector3::new(0.0, 0.0, -1.0),
            d: 5.0,
        }
    }

    /// Samples a top surface height(x, y) on a 1 cm lattice, as a ToF would.
    fn sample(f: impl Fn(f64, f64) -> Option<f64>, half: f64) -> Vec<Point3<f64>> {
        let mut pts = Vec::new();
        let n = (half / 0.01) as i64;
        for i in -n..=n {
            for j in -n..=n {
                let (x, y) = (i as f64 * 0.01 + 0.003, j as f64 * 0.01 + 0.002);
                if let Some(h) = f(x, y) {
                    pts.push(Point3::new(x, y, 5.0 - h));
                }
            }
        }
        pts
    }

    #[test]
    fn box_gives_its_volume_extent_and_height() {
        // 0.8 x 0.4 x 0.3 m box.
        let pts = sample(|x, y| (x.abs() < 0.4 && y.abs() < 0.2).then_some(0.3), 0.6);
        let f = Fragment::measure(&pts, &floor(), 98.0);
        assert!((f.height_m - 0.3).abs() < 1e-6);
        // Its sides are hidden from the cameras above: half their shadow
        // (1.3 cm all round at these rays) is taken as rock, +5%.
        assert!(
            (f.volume_m3 - 0.096).abs() / 0.096 < 0.08,
            "{}",
            f.volume_m3
        );
        assert!(
            (f.size_m[0] - 0.8).abs() < 0.03 && (f.size_m[1] - 0.4).abs() < 0.03,
            "{:?}",
            f.size_m
        );
        assert!((f.centroid_m[2] - 4.85).abs() < 0.01, "{:?}", f.centroid_m);
        assert!(
            (f.crack_point_m[2] - 4.7).abs() < 1e-6,
            "crack point on the top face: {:?}",
            f.crack_point_m
        );
    }

    #[test]
    fn the_hidden_side_of_a_rock_off_axis_is_filled_away_from_the_cameras() {
        // A dome 2 m to the side of the cameras: its far flank is hidden.
        // Points are what the cameras see: surface points whose ray from
        // the origin meets nothing nearer.
        let (cx, r, top) = (2.5, 0.25, 0.5);
        let surface = |x: f64, y: f64| {
            let q = 1.0 - ((x - cx) / r).powi(2) - (y / r).powi(2);
            (q > 0.0).then(|| top * q.sqrt())
        };
        let visible = |x: f64, y: f64, h: f64| {
            // March from the point towards the origin; hidden if under the dome.
            (1..40).all(|k| {
                let t = k as f64 / 40.0 * 0.5;
                let (px, py, pz) = (x * (1.0 - t), y * (1.0 - t), (5.0 - h) * (1.0 - t));
                surface(px, py).is_none_or(|s| 5.0 - pz > s + 1e-9)
            })
        };
        let mut pts = Vec::new();
        for i in -40..=40 {
            for j in -40..=40 {
                let (x, y) = (cx + i as f64 * 0.01, j as f64 * 0.01);
                if let Some(h) = surface(x, y).filter(|&h| h > 0.03) {
                    if visible(x, y, h) {
                        pts.push(Point3::new(x, y, 5.0 - h));
                    }
                }
            }
        }
        let all = sample(|x, y| surface(x + cx, y).filter(|&h| h > 0.03), 0.3);
        assert!(pts.len() + 100 < all.len(), "some of the dome is hidden");
        let f = Fragment::measure(&pts, &floor(), 98.0);
        // The true centroid is on the axis (x = 2.5):
        // what was seen alone sits nearer the cameras; the fill moves it back.
        let seen_only = pts.iter().fold(0.0, |a, p| a + p.x) / pts.len() as f64;
        assert!(
            seen_only < cx - 0.02,
            "the visible points lean to the cameras: {seen_only}"
        );
        assert!(
            (f.centroid_m[0] - cx).abs() < 0.01,
            "centroid {:?} within 1 cm of the axis",
            f.centroid_m
        );
        let v = 2.0 / 3.0 * std::f64::consts::PI * r * r * top;
        // Half the shadow is more than this steep dome hides (its flank
        // drops nearly straight): the estimate errs high, within 15%.
        assert!((f.volume_m3 - v).abs() / v < 0.15, "{} vs {v}", f.volume_m3);
    }

    #[test]
    fn half_ellipsoid_volume_and_crack_point_on_top() {
        // Semi-axes 0.5, 0.3 (floor) and 0.25 (height): V = 2/3 pi a b c.
        let (a, b, c) = (0.5, 0.3, 0.25);
        let pts = sample(
            |x, y| {
                let q = 1.0 - (x / a).powi(2) - (y / b).powi(2);
                (q > 0.0).then(|| c * q.sqrt())
            },
            0.6,
        );
        let f = Fragment::measure(&pts, &floor(), 98.0);
        let v = 2.0 / 3.0 * std::f64::consts::PI * a * b * c;
        assert!((f.volume_m3 - v).abs() / v < 0.08, "{} vs {v}", f.volume_m3);
        assert!((f.height_m - c).abs() < 0.01);
        assert!(
            (f.size_m[0] - 1.0).abs() < 0.04 && (f.size_m[1] - 0.6).abs() < 0.04,
            "{:?}",
            f.size_m
        );
        // The crack point is on the surface straight above the centroid.
        let top = 5.0 - c;
        assert!(
            (f.crack_point_m[2] - top).abs() < 0.005,
            "{:?}",
            f.crack_point_m
        );
        assert!(f.crack_point_m[0].abs() < 0.02 && f.crack_point_m[1].abs() < 0.02);
        assert!(
            f.crack_normal[2] < -0.99,
            "normal points up, towards the camera: {:?}",
            f.crack_normal
        );
    }
}
