//! Where the ToF camera saw nothing: patches of the cloud with no return.
//!
//! A dark or wet rock at range sends too little of the Helios2's light back
//! for a depth. Its pixels are invalid, its region gets no points, and it
//! would leave the result without a word: the breaker would not know a rock
//! is there. A patch of invalid pixels as large as a rock is reported
//! instead, placed where it meets the floor plane (a rock's top lies a few
//! pixels off that in the RGB image: the cameras are centimetres apart and
//! metres up).
//!
//! Not every hole is a rock. The winze opening returns nothing from its
//! depths either, but its walls fall away below the floor: the returns
//! around it lie under the floor plane, where around a rock they lie on it
//! (the floor) or above it (the rock's lit flanks). A patch whose
//! surrounding returns are largely below the floor is a drop, and is left
//! out.
//!
//! Pure: a cloud, its rays, the floor plane and the calibration in; patches
//! out.

use crate::calib::rays::TofRays;
use crate::calib::Calibration;
use crate::frame::TofCloud;
use crate::plane::{axes, Plane};
use crate::union_find::UnionFind;
use nalgebra::{Point2, Point3, Vector3};

/// What makes a patch without returns worth reporting.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoDepthParams {
    /// Smallest patch, square metres of floor.
    pub min_area_m2: f64,
    /// A surrounding return this far below the floor plane is a drop's wall.
    pub drop_m: f64,
    /// A patch whose surrounding returns are at least this share below the
    /// floor is a drop (the winze opening), not a rock.
    pub drop_share: f64,
}

impl Default for NoDepthParams {
    fn default() -> Self {
        NoDepthParams {
            // A 0.11 m square: under the smallest rock the breaker is sent to
            // (0.15 m across), over any cluster of dust drop-outs.
            min_area_m2: 0.01,
            // Twenty times the floor fit's RMS on the simulated rigs (4-7 mm),
            // and well under any winze's depth.
            drop_m: 0.1,
            // Mixed pixels along a drop's rim take ranges anywhere between
            // the rim and the depths: most of them fall below the floor.
            drop_share: 0.2,
        }
    }
}

/// A patch of the ToF frame with no return, as it would lie on the floor.
#[derive(Clone, Debug, PartialEq)]
pub struct NoDepthPatch {
    /// ToF pixels in the patch.
    pub tof_px: usize,
    /// Its area on the floor plane, square metres.
    pub area_m2: f64,
    /// Its centre on the floor plane, RGB camera frame, metres.
    pub centroid_m: Point3<f64>,
    /// Its extent along the floor: longest, then across, metres.
    pub size_m: [f64; 2],
    /// Full-resolution RGB pixels it covers (inside the image).
    pub area_px: u64,
    /// `[x0, y0, x1, y1]`, inclusive-exclusive, RGB pixels.
    pub bbox_px: [u32; 4],
    /// Its centre in the RGB image.
    pub centroid_px: [f64; 2],
    /// Where its pixels fall in the RGB image (those inside it): the
    /// caller can tell whether a region it found lies there.
    pub rgb_px: Vec<[u32; 2]>,
    /// Returns around it.
    pub ring: usize,
    /// The share of them more than `drop_m` below the floor.
    pub ring_below: f64,
}

/// Patches of at least `min_area_m2` with no return and no drop around them,
/// largest first.
pub fn no_depth_patches(
    cloud: &TofCloud,
    rays: &TofRays,
    floor: &Plane,
    cal: &Calibration,
    rgb_size: (u32, u32),
    p: &NoDepthParams,
) -> Vec<NoDepthPatch> {
    let (w, h) = (cloud.width as usize, cloud.height as usize);
    if w == 0 || h == 0 || cloud.points.len() != w * h {
        return Vec::new();
    }
    let mut patches: Vec<NoDepthPatch> = invalid_components(cloud)
        .into_iter()
        .filter_map(|pixels| patch(cloud, &pixels, rays, floor, cal, rgb_size, p))
        .collect();
    patches.sort_by(|a, b| b.area_m2.total_cmp(&a.area_m2));
    patches
}

/// The 8-connected components of invalid pixels, each as its pixel indices.
fn invalid_components(cloud: &TofCloud) -> Vec<Vec<usize>> {
    let (w, h) = (cloud.width as usize, cloud.height as usize);
    let invalid = |i: usize| cloud.points[i].is_none();
    let mut sets = UnionFind::new(w * h);
    for i in (0..w * h).filter(|&i| invalid(i)) {
        // The neighbours already visited: left, and the three above.
        let (x, y) = (i % w, i / w);
        if x > 0 && invalid(i - 1) {
            sets.union(i as u32, (i - 1) as u32);
        }
        if y > 0 {
            for xx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                let j = (y - 1) * w + xx;
                if invalid(j) {
                    sets.union(i as u32, j as u32);
                }
            }
        }
    }
    let mut by_root: std::collections::HashMap<u32, Vec<usize>> = Default::default();
    for i in (0..w * h).filter(|&i| invalid(i)) {
        by_root.entry(sets.find(i as u32)).or_default().push(i);
    }
    let mut out: Vec<Vec<usize>> = by_root.into_values().collect();
    out.sort_by_key(|c| c[0]);
    out
}

/// One component as a patch on the floor, or `None` when it is too small,
/// meets no floor, or is a drop.
fn patch(
    cloud: &TofCloud,
    pixels: &[usize],
    rays: &TofRays,
    floor: &Plane,
    cal: &Calibration,
    (rw, rh): (u32, u32),
    p: &NoDepthParams,
) -> Option<NoDepthPatch> {
    let w = cloud.width as usize;
    let f_tof = rays.lens.k[(0, 0)];
    let f_rgb = cal.rgb.k[(0, 0)];
    let origin = Point3::from(cal.tof_to_rgb.translation.vector);
    // A pixel's footprint on a surface at depth z is (z / f)^2; its point on
    // the floor, in the RGB frame, with the ToF depth it lies at.
    let on_floor = |i: usize| -> Option<(Point3<f64>, f64)> {
        let ray = rays.ray(&Point2::new((i % w) as f64, (i / w) as f64));
        let dir = cal.tof_to_rgb.rotation * ray;
        let t = -floor.height(&origin) / floor.normal.dot(&dir);
        (t > 0.0).then(|| (origin + dir * t, t * ray.z))
    };
    // Cheap test first: the footprint at the component's first pixel bounds
    // its area well enough to skip the specks.
    let (_, z0) = on_floor(pixels[0])?;
    if (pixels.len() as f64) * 4.0 * (z0 / f_tof).powi(2) < p.min_area_m2 {
        return None;
    }
    let mut pts = Vec::with_capacity(pixels.len());
    let (mut area_m2, mut area_px) = (0.0, 0.0);
    let mut bbox = [u32::MAX, u32::MAX, 0, 0];
    let (mut sx, mut sy, mut inside) = (0.0, 0.0, 0.0);
    let mut rgb_px = Vec::new();
    for &i in pixels {
        let Some((q, z_tof)) = on_floor(i) else {
            continue;
        };
        let footprint = (z_tof / f_tof).powi(2);
        area_m2 += footprint;
        pts.push(q);
        let Some(px) = cal.rgb.project(&q) else {
            continue;
        };
        if px.x < 0.0 || px.y < 0.0 || px.x >= rw as f64 || px.y >= rh as f64 {
            continue;
        }
        let a = footprint * (f_rgb / q.z).powi(2);
        area_px += a;
        sx += px.x * a;
        sy += px.y * a;
        inside += a;
        let (x, y) = (px.x as u32, px.y as u32);
        rgb_px.push([x, y]);
        bbox = [
            bbox[0].min(x),
            bbox[1].min(y),
            bbox[2].max(x + 1),
            bbox[3].max(y + 1),
        ];
    }
    if area_m2 < p.min_area_m2 || inside == 0.0 {
        return None;
    }
    let (ring, ring_below) = ring_below_floor(cloud, pixels, floor, cal, p.drop_m);
    if ring_below >= p.drop_share {
        return None;
    }
    let n = pts.len() as f64;
    let centroid = Point3::from(pts.iter().map(|q| q.coords).sum::<Vector3<f64>>() / n);
    Some(NoDepthPatch {
        tof_px: pixels.len(),
        area_m2,
        centroid_m: centroid,
        size_m: extent_along_floor(&pts, &centroid, &floor.normal),
        area_px: area_px.round() as u64,
        bbox_px: bbox,
        centroid_px: [sx / inside, sy / inside],
        rgb_px,
        ring,
        ring_below,
    })
}

/// The valid pixels touching a component (8-neighbours), and the share of
/// them more than `drop_m` below the floor.
fn ring_below_floor(
    cloud: &TofCloud,
    pixels: &[usize],
    floor: &Plane,
    cal: &Calibration,
    drop_m: f64,
) -> (usize, f64) {
    let (w, h) = (cloud.width as usize, cloud.height as usize);
    let mut seen = std::collections::HashSet::new();
    let (mut ring, mut below) = (0usize, 0usize);
    for &i in pixels {
        for j in crate::raster::neighbours8(i, w, h) {
            let Some(q) = cloud.points[j] else {
                continue;
            };
            if !seen.insert(j) {
                continue;
            }
            ring += 1;
            below += (floor.height(&cal.to_rgb(&q.cast::<f64>())) < -drop_m) as usize;
        }
    }
    (ring, below as f64 / ring.max(1) as f64)
}

/// Extent of points along the floor: along their principal direction in
/// the plane, then across it.
fn extent_along_floor(pts: &[Point3<f64>], c: &Point3<f64>, n: &Vector3<f64>) -> [f64; 2] {
    let (e1, e2) = axes(n);
    let uv: Vec<(f64, f64)> = pts
        .iter()
        .map(|q| ((q - c).dot(&e1), (q - c).dot(&e2)))
        .collect();
    let (mut suu, mut suv, mut svv) = (0.0, 0.0, 0.0);
    for &(u, v) in &uv {
        suu += u * u;
        suv += u * v;
        svv += v * v;
    }
    let angle = 0.5 * (2.0 * suv).atan2(suu - svv);
    let (ca, sa) = (angle.cos(), angle.sin());
    let span = |f: &dyn Fn(f64, f64) -> f64| {
        let (lo, hi) = uv.iter().fold((f64::MAX, f64::MIN), |(lo, hi), &(u, v)| {
            let s = f(u, v);
            (lo.min(s), hi.max(s))
        });
        (hi - lo).max(0.0)
    };
    let a = span(&|u, v| u * ca + v * sa);
    let b = span(&|u, v| -u * sa + v * ca);
    [a.max(b), a.min(b)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::model::camera_matrix;
    use crate::calib::Intrinsics;
    use nalgebra::{Matrix3, Rotation3, Vector3};

    /// A ToF camera of the Helios2's size and field (640x480, 69 degrees)
    /// looking straight down at a floor 5 m away, the RGB camera 5 cm
    /// beside it; the cloud from `height(x, y)` (metres above the floor,
    /// `None` for no return).
    fn scene(height: impl Fn(f64, f64) -> Option<f64>) -> (TofCloud, TofRays, Plane, Calibration) {
        let (w, h) = (640u32, 480u32);
        let lens = Intrinsics {
            k: camera_matrix(466.0, 466.0, 319.5, 239.5),
            dist: Default::default(),
        };
        let rays = TofRays::from_lens(lens, (w, h));
        let mut points = Vec::new();
        for v in 0..h {
            for u in 0..w {
                let r = rays.ray(&Point2::new(u as f64, v as f64));
                let (x, y) = (r.x * 5.0, r.y * 5.0);
                points.push(height(x, y).map(|hh| {
                    let z = 5.0 - hh;
                    Point3::new((r.x * z) as f32, (r.y * z) as f32, z as f32)
                }));
            }
        }
        let cloud = TofCloud {
            width: w,
            height: h,
            intensity: vec![0; points.len()],
            points,
        };
        let cal = Calibration::new(
            Matrix3::new(480.0, 0.0, 319.5, 0.0, 480.0, 239.5, 0.0, 0.0, 1.0),
            [0.0; 5],
            Rotation3::identity(),
            Vector3::new(0.05, 0.0, 0.0),
        );
        // The floor in the RGB frame: z = 5 (the translation is along x).
        let floor = Plane {
            normal: -Vector3::z(),
            d: 5.0,
        };
        (cloud, rays, floor, cal)
    }

    fn square(x: f64, y: f64, half: f64) -> bool {
        x.abs() < half && y.abs() < half
    }

    #[test]
    fn a_dark_rock_on_the_floor_is_a_patch_where_it_lies() {
        // A 0.4 m rock 0.3 m high that returns nothing, at (0.5, 0.2).
        let (cloud, rays, floor, cal) =
            scene(|x, y| (!square(x - 0.5, y - 0.2, 0.2)).then_some(0.0));
        let found = no_depth_patches(&cloud, &rays, &floor, &cal, (640, 480), &Default::default());
        assert_eq!(found.len(), 1, "{found:?}");
        let p = &found[0];
        assert!((p.area_m2 - 0.16).abs() < 0.02, "{p:?}");
        // The RGB frame is the ToF frame shifted 5 cm along x.
        assert!((p.centroid_m.x - 0.55).abs() < 0.03, "{p:?}");
        assert!((p.centroid_m.y - 0.2).abs() < 0.03, "{p:?}");
        assert!((p.size_m[0] - 0.4).abs() < 0.05 && (p.size_m[1] - 0.4).abs() < 0.05);
        // 0.55 m / 5 m * 480 px + 319.5: the RGB pixel of its centre.
        assert!((p.centroid_px[0] - 372.3).abs() < 4.0, "{p:?}");
        assert!((p.centroid_px[1] - 258.7).abs() < 4.0, "{p:?}");
        // 0.4 m at 5 m is 38 RGB pixels a side.
        assert!((p.area_px as f64 - 38.4 * 38.4).abs() < 250.0, "{p:?}");
        assert!(p.ring > 150 && p.ring_below == 0.0, "{p:?}");
    }

    #[test]
    fn a_drop_into_the_winze_is_not_a_patch() {
        // An opening 1 m square whose walls are seen a metre down, its
        // depths returning nothing.
        let (cloud, rays, floor, cal) = scene(|x, y| {
            if square(x, y, 0.5) {
                None
            } else if square(x, y, 0.56) {
                Some(-1.0)
            } else {
                Some(0.0)
            }
        });
        let found = no_depth_patches(&cloud, &rays, &floor, &cal, (640, 480), &Default::default());
        assert!(found.is_empty(), "{found:?}");
    }

    #[test]
    fn specks_and_small_holes_are_not_patches() {
        // Every 13th pixel missing (dust), and an 8 cm hole.
        let (mut cloud, rays, floor, cal) = scene(|x, y| (!square(x, y, 0.04)).then_some(0.0));
        for i in (0..cloud.points.len()).step_by(13) {
            cloud.points[i] = None;
        }
        let found = no_depth_patches(&cloud, &rays, &floor, &cal, (640, 480), &Default::default());
        assert!(found.is_empty(), "{found:?}");
    }
}
