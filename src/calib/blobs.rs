//! Circle-centre candidates in an 8-bit image: a threshold sweep, connected
//! components as row runs, shape filters from the components' moments, and
//! a grey-weighted sub-pixel centre.
//!
//! Why a sweep: a board under a mine lamp is lit unevenly, so no single
//! threshold separates every circle; a circle is whatever stays a compact,
//! elliptic, convex blob over several thresholds. Why moments: a circle seen
//! in perspective is an ellipse, and an ellipse's area is fixed by its second
//! moments (area = 4 pi sqrt(det cov)), so one ratio rejects rings, notches and
//! merged blobs at any tilt without tracing contours.

use image::GrayImage;
use nalgebra::{Matrix2, Point2};
use rayon::prelude::*;

/// A circle candidate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Blob {
    /// Sub-pixel centre (pixel centres at integer coordinates).
    pub centre: Point2<f64>,
    /// Radius of the circle of the same area, pixels.
    pub radius: f64,
    /// Thresholds at which it was found.
    pub repeats: u32,
}

#[derive(Clone, Copy, Debug)]
pub struct BlobParams {
    /// Blobs to find are darker than their surround (a dark-on-light board).
    pub dark: bool,
    /// Thresholds swept between the image's darkest and brightest values.
    pub levels: u32,
    pub min_area_px: f64,
    /// As a share of the image area.
    pub max_area_frac: f64,
    /// Thresholds a blob must survive.
    pub min_repeats: u32,
    /// Smallest minor/major axis ratio (0.2 allows about 78 degrees of tilt).
    pub min_axis_ratio: f64,
    /// Area over the area of the ellipse with the same moments.
    pub fill_range: (f64, f64),
    /// Area over convex-hull area, checked from this size up (small blobs
    /// are too coarse for a hull to mean anything).
    pub min_convexity: f64,
    pub convexity_from_area_px: f64,
}

impl Default for BlobParams {
    fn default() -> Self {
        BlobParams {
            dark: true,
            levels: 20,
            min_area_px: 2.0,
            max_area_frac: 0.02,
            min_repeats: 3,
            min_axis_ratio: 0.2,
            fill_range: (0.8, 1.2),
            min_convexity: 0.88,
            convexity_from_area_px: 40.0,
        }
    }
}

/// One connected component at one threshold.
#[derive(Clone, Copy, Debug)]
struct Component {
    centre: Point2<f64>,
    area: f64,
}

#[derive(Clone, Copy, Default)]
struct Moments {
    n: f64,
    sx: f64,
    sy: f64,
    sxx: f64,
    syy: f64,
    sxy: f64,
    border: bool,
}

impl Moments {
    /// Adds the pixels x0..=x1 of row y in closed form.
    fn add_run(&mut self, y: f64, x0: f64, x1: f64) {
        let n = x1 - x0 + 1.0;
        let sx = (x0 + x1) * n / 2.0;
        let sxx = (x1 * (x1 + 1.0) * (2.0 * x1 + 1.0) - (x0 - 1.0) * x0 * (2.0 * x0 - 1.0)) / 6.0;
        self.n += n;
        self.sx += sx;
        self.sy += y * n;
        self.sxx += sxx;
        self.syy += y * y * n;
        self.sxy += y * sx;
    }

    fn centre(&self) -> Point2<f64> {
        Point2::new(self.sx / self.n, self.sy / self.n)
    }

    /// Covariance of the covered area (each pixel a unit square).
    fn cov(&self) -> Matrix2<f64> {
        let c = self.centre();
        let xx = self.sxx / self.n - c.x * c.x + 1.0 / 12.0;
        let yy = self.syy / self.n - c.y * c.y + 1.0 / 12.0;
        let xy = self.sxy / self.n - c.x * c.y;
        Matrix2::new(xx, xy, xy, yy)
    }
}

#[derive(Clone, Copy)]
struct Run {
    y: u32,
    x0: u32,
    x1: u32,
}

/// Runs of pixels below `t` (8-connected components), and the components
/// that pass the shape filters.
fn components_at(img: &GrayImage, t: u8, p: &BlobParams) -> Vec<Component> {
    let (w, h) = img.dimensions();
    let raw = img.as_raw();
    let mut runs: Vec<Run> = Vec::new();
    let mut sets = crate::union_find::UnionFind::default();
    let mut prev = 0..0;
    for y in 0..h {
        let row = &raw[(y * w) as usize..((y + 1) * w) as usize];
        let start = runs.len();
        let mut x = 0usize;
        while x < row.len() {
            if row[x] < t {
                let x0 = x;
                while x < row.len() && row[x] < t {
                    x += 1;
                }
                runs.push(Run {
                    y,
                    x0: x0 as u32,
                    x1: (x - 1) as u32,
                });
                sets.push();
            } else {
                x += 1;
            }
        }
        // Join with the previous row's overlapping runs (8-connectivity).
        let mut k = prev.start;
        for r in start..runs.len() {
            let (b0, b1) = (runs[r].x0, runs[r].x1);
            while k < prev.end && runs[k].x1 + 1 < b0 {
                k += 1;
            }
            let mut m = k;
            while m < prev.end && runs[m].x0 <= b1 + 1 {
                sets.union(m as u32, r as u32);
                m += 1;
            }
        }
        prev = start..runs.len();
    }
    let mut moments: Vec<Moments> = vec![Moments::default(); runs.len()];
    let mut roots = vec![0u32; runs.len()];
    for (i, r) in runs.iter().enumerate() {
        let root = sets.find(i as u32);
        roots[i] = root;
        let m = &mut moments[root as usize];
        m.add_run(r.y as f64, r.x0 as f64, r.x1 as f64);
        m.border |= r.y == 0 || r.y == h - 1 || r.x0 == 0 || r.x1 == w - 1;
    }
    let max_area = p.max_area_frac * (w as f64 * h as f64);
    let mut keep = Vec::new();
    let mut hull_of: Vec<usize> = Vec::new();
    for (i, m) in moments.iter().enumerate() {
        if roots[i] != i as u32 || m.n < p.min_area_px || m.n > max_area || m.border {
            continue;
        }
        let cov = m.cov();
        let (tr, det) = (cov.trace(), cov.determinant());
        let disc = (tr * tr / 4.0 - det).max(0.0).sqrt();
        let (l1, l2) = (tr / 2.0 + disc, tr / 2.0 - disc);
        if l2 <= 0.0 || (l2 / l1).sqrt() < p.min_axis_ratio {
            continue;
        }
        let fill = m.n / (4.0 * std::f64::consts::PI * det.sqrt());
        // Tiny blobs are too coarse for the ellipse ratio to be tight.
        let slack = (2.0 / m.n.sqrt()).min(0.5);
        if fill < p.fill_range.0 - slack || fill > p.fill_range.1 + slack {
            continue;
        }
        if m.n >= p.convexity_from_area_px {
            hull_of.push(i);
        }
        keep.push(i);
    }
    if !hull_of.is_empty() {
        let mut corners: std::collections::HashMap<u32, Vec<Point2<f64>>> =
            hull_of.iter().map(|&i| (i as u32, Vec::new())).collect();
        for (i, r) in runs.iter().enumerate() {
            if let Some(v) = corners.get_mut(&roots[i]) {
                let (y, x0, x1) = (r.y as f64, r.x0 as f64, r.x1 as f64 + 1.0);
                v.extend([
                    Point2::new(x0, y),
                    Point2::new(x1, y),
                    Point2::new(x0, y + 1.0),
                    Point2::new(x1, y + 1.0),
                ]);
            }
        }
        keep.retain(|&i| match corners.get(&(i as u32)) {
            Some(pts) => moments[i].n / hull_area(pts.clone()) >= p.min_convexity,
            None => true,
        });
    }
    keep.into_iter()
        .map(|i| Component {
            centre: moments[i].centre(),
            area: moments[i].n,
        })
        .collect()
}

/// Area of the convex hull (monotone chain).
fn hull_area(mut pts: Vec<Point2<f64>>) -> f64 {
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    pts.dedup();
    if pts.len() < 3 {
        return 0.0;
    }
    let cross = |o: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>| {
        (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
    };
    let mut hull: Vec<Point2<f64>> = Vec::with_capacity(pts.len() * 2);
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Point2<f64>>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for p in iter {
            while hull.len() >= start + 2
                && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(*p);
        }
        hull.pop();
    }
    let n = hull.len();
    (0..n)
        .map(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % n]);
            a.x * b.y - b.x * a.y
        })
        .sum::<f64>()
        .abs()
        / 2.0
}

fn percentile_levels(img: &GrayImage, levels: u32) -> Vec<u8> {
    let mut hist = [0u64; 256];
    for &v in img.as_raw() {
        hist[v as usize] += 1;
    }
    let total: u64 = hist.iter().sum();
    let at = |q: f64| {
        let target = (q * total as f64) as u64;
        let mut acc = 0;
        for (v, &c) in hist.iter().enumerate() {
            acc += c;
            if acc > target {
                return v as f64;
            }
        }
        255.0
    };
    // The darkest pixel to the brightest (ignoring a few hot pixels): a
    // small or distant board may be far less than 1% of the image.
    let (lo, hi) = (at(0.0), at(0.9995));
    if hi - lo < 8.0 {
        return Vec::new();
    }
    (1..=levels)
        .map(|k| (lo + (hi - lo) * k as f64 / (levels + 1) as f64).round() as u8)
        .collect()
}

/// The image in which the blobs sought are the dark ones.
pub(crate) fn dark_blobs(img: &GrayImage, dark: bool) -> std::borrow::Cow<'_, GrayImage> {
    if dark {
        std::borrow::Cow::Borrowed(img)
    } else {
        std::borrow::Cow::Owned(GrayImage::from_fn(img.width(), img.height(), |x, y| {
            image::Luma([255 - img.get_pixel(x, y)[0]])
        }))
    }
}

/// Circle candidates: blobs that keep their centre over `min_repeats`
/// thresholds, each centre refined by a grey-weighted centroid.
pub fn detect_blobs(img: &GrayImage, p: &BlobParams) -> Vec<Blob> {
    let img = &*dark_blobs(img, p.dark);
    let levels = percentile_levels(img, p.levels);
    let per_level: Vec<Vec<Component>> = levels
        .par_iter()
        .map(|&t| components_at(img, t, p))
        .collect();
    // Group across levels: a blob at a higher threshold contains the same
    // circle at a lower one, and its centre stays within a fraction of its size.
    struct Group {
        centre: Point2<f64>,
        sum: Point2<f64>,
        areas: Vec<f64>,
    }
    let mut groups: Vec<Group> = Vec::new();
    // The first group (in creation order) near a component, looked up in a
    // grid of cells: a dim, noisy view has tens of thousands of specks per
    // sweep, and a scan over every group made grouping quadratic (1.5 s a
    // view). A component joins a group within half its radius plus half a
    // pixel, so with cells twice that wide (and a margin for the group's
    // centre drifting as it averages) the 3x3 cells around it hold every
    // candidate.
    let largest = per_level
        .iter()
        .flatten()
        .map(|c| c.area)
        .fold(0.0, f64::max);
    let cell = 2.0 * (0.5 * (largest / std::f64::consts::PI).sqrt() + 0.5) + 4.0;
    let key = |p: &Point2<f64>| ((p.x / cell).floor() as i64, (p.y / cell).floor() as i64);
    let mut grid: std::collections::HashMap<(i64, i64), Vec<usize>> = Default::default();
    for comps in &per_level {
        for c in comps {
            let r = (c.area / std::f64::consts::PI).sqrt();
            let (kx, ky) = key(&c.centre);
            let near = (-1..=1)
                .flat_map(|dy| (-1..=1).map(move |dx| (kx + dx, ky + dy)))
                .filter_map(|k| grid.get(&k))
                .flatten()
                .copied()
                .filter(|&i| {
                    let g = &groups[i];
                    let rg = (g.areas[g.areas.len() / 2] / std::f64::consts::PI).sqrt();
                    (g.centre - c.centre).norm() < 0.5 * r.min(rg) + 0.5
                })
                .min();
            match near {
                Some(i) => {
                    let g = &mut groups[i];
                    g.sum += c.centre.coords;
                    g.areas.push(c.area);
                    g.centre = g.sum / g.areas.len() as f64;
                }
                None => {
                    grid.entry(key(&c.centre)).or_default().push(groups.len());
                    groups.push(Group {
                        centre: c.centre,
                        sum: c.centre,
                        areas: vec![c.area],
                    });
                }
            }
        }
    }
    let mut found: Vec<(Point2<f64>, f64, u32)> = groups
        .into_iter()
        .filter(|g| g.areas.len() as u32 >= p.min_repeats)
        .map(|mut g| {
            g.areas.sort_by(f64::total_cmp);
            let radius = (g.areas[g.areas.len() / 2] / std::f64::consts::PI).sqrt();
            (g.centre, radius, g.areas.len() as u32)
        })
        .collect();
    // A dark speck inside a circle is a blob of its own at low thresholds;
    // circles of a board never overlap, so a much smaller blob whose centre
    // lies inside a larger one is part of it. Not any smaller one: two
    // neighbouring circles merged at a high threshold make a blob only
    // sqrt(2) times as wide, and the board's shadow is a dark blob twenty
    // times a circle's size beside them; neither may swallow circles.
    // (The distance test takes the larger blob as a disc of its area.)
    found.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut kept: Vec<(Point2<f64>, f64, u32)> = Vec::with_capacity(found.len());
    for f in found {
        if kept
            .iter()
            .all(|k| f.1 > 0.5 * k.1 || f.1 < 0.1 * k.1 || (k.0 - f.0).norm() > k.1 + 0.5)
        {
            kept.push(f);
        }
    }
    kept.into_iter()
        .map(|(c, radius, repeats)| Blob {
            centre: refine_centre(img, c, radius),
            radius,
            repeats,
        })
        .collect()
}

/// The image at half size, each pixel the mean of a 2x2 block.
pub fn half_size(img: &GrayImage) -> GrayImage {
    let (w, h) = img.dimensions();
    GrayImage::from_fn(w / 2, h / 2, |x, y| {
        let s: u32 = [(0, 0), (1, 0), (0, 1), (1, 1)]
            .iter()
            .map(|&(dx, dy)| img.get_pixel(2 * x + dx, 2 * y + dy)[0] as u32)
            .sum();
        image::Luma([((s + 2) / 4) as u8])
    })
}

/// Blobs found at half size, mapped back and refined at full size: a
/// quarter of the work for the sweep, full precision for the centres.
pub fn detect_blobs_coarse(img: &GrayImage, p: &BlobParams) -> Vec<Blob> {
    let half = half_size(img);
    let full = &*dark_blobs(img, p.dark);
    detect_blobs(&half, p)
        .into_iter()
        .map(|b| {
            // Half-size pixel i covers full-size pixels 2i and 2i + 1.
            let c = Point2::new(2.0 * b.centre.x + 0.5, 2.0 * b.centre.y + 0.5);
            let radius = 2.0 * b.radius;
            let c1 = refine_centre(full, c, radius);
            Blob {
                centre: refine_centre(full, c1, radius),
                radius,
                repeats: b.repeats,
            }
        })
        .collect()
}

/// Grey-weighted centroid of a dark blob: weight = how much darker than the
/// surrounding board a pixel is, relative to the board. Binary centroids
/// move by whole pixels as the threshold changes; this uses the anti-aliased
/// edge, which matters for the ToF image where a circle may be three pixels
/// wide.
///
/// The board around the blob is a plane in grey, not a constant: a tilted
/// board's ToF return falls with range across the window, and against a
/// constant the darker side of the rim would pull the centroid towards it
/// by tenths of a millimetre per view, the same way on every circle.
pub fn refine_centre(img: &GrayImage, c: Point2<f64>, radius: f64) -> Point2<f64> {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let (inner, outer) = window_radii(radius);
    let (x0, x1) = ((c.x - outer).floor() as i64, (c.x + outer).ceil() as i64);
    let (y0, y1) = ((c.y - outer).floor() as i64, (c.y + outer).ceil() as i64);
    if x0 < 0 || y0 < 0 || x1 >= w || y1 >= h {
        return c;
    }
    let grey = |x: i64, y: i64| img.get_pixel(x as u32, y as u32)[0] as f64;
    let dist = |x: i64, y: i64| ((x as f64 - c.x).powi(2) + (y as f64 - c.y).powi(2)).sqrt();
    let ring: Vec<(f64, f64, f64)> = (y0..=y1)
        .flat_map(|y| (x0..=x1).map(move |x| (x, y)))
        .filter(|&(x, y)| dist(x, y) > inner && dist(x, y) <= outer)
        .map(|(x, y)| (x as f64 - c.x, y as f64 - c.y, grey(x, y)))
        .collect();
    let Some(bg) = background_plane(&ring) else {
        return c;
    };
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for y in y0..=y1 {
        for x in x0..=x1 {
            if dist(x, y) <= inner {
                let (dx, dy) = (x as f64 - c.x, y as f64 - c.y);
                // Relative darkness: light falls on circle and board alike,
                // so the circle's grey scales with the board's around it.
                let board = (bg[0] + bg[1] * dx + bg[2] * dy).max(1.0);
                let wgt = (1.0 - grey(x, y) / board).max(0.0);
                sw += wgt;
                sx += wgt * x as f64;
                sy += wgt * y as f64;
            }
        }
    }
    if sw <= 0.0 {
        return c;
    }
    let r = Point2::new(sx / sw, sy / sw);
    // A neighbour or clutter inside the window can drag the centroid; keep
    // the refinement only when it stays inside the blob.
    if (r - c).norm() < 0.5 * radius + 0.5 {
        r
    } else {
        c
    }
}

/// The radii of `refine_centre`'s window around a blob of `radius`: the
/// blob and its blurred rim inside the first, the board's ring out to the
/// second.
fn window_radii(radius: f64) -> (f64, f64) {
    (radius * 1.4 + 1.0, radius * 1.9 + 1.5)
}

/// Whether the image reaches full scale (255) on more than a twentieth of
/// `refine_centre`'s window around a blob. There the board's grey is not
/// known, the rim's partly covered pixels clip where the light is
/// strongest, and the centre follows the light across the circle: by up to
/// 0.07 px a circle, 0.02 px on a view's mean, on noise-free simulated
/// boards lit like the winze (docs/performance.md, "An overexposed board").
pub fn window_clipped(img: &GrayImage, c: Point2<f64>, radius: f64) -> bool {
    let (_, outer) = window_radii(radius);
    let (w, h) = (img.width() as i64, img.height() as i64);
    let (x0, x1) = (
        ((c.x - outer).floor() as i64).max(0),
        ((c.x + outer).ceil() as i64).min(w - 1),
    );
    let (y0, y1) = (
        ((c.y - outer).floor() as i64).max(0),
        ((c.y + outer).ceil() as i64).min(h - 1),
    );
    let (mut all, mut full) = (0usize, 0usize);
    for y in y0..=y1 {
        for x in x0..=x1 {
            if (x as f64 - c.x).hypot(y as f64 - c.y) <= outer {
                all += 1;
                full += usize::from(img.get_pixel(x as u32, y as u32)[0] == 255);
            }
        }
    }
    full * 20 > all
}

/// Grey level around a blob as `a + b dx + c dy`, fitted to the ring
/// (offsets from the blob, grey) by least squares on the pixels near its
/// median, then again on those near the first fit: a neighbouring circle's
/// blurred rim or a shadow may reach into the ring of a small blob.
fn background_plane(ring: &[(f64, f64, f64)]) -> Option<[f64; 3]> {
    let fit = |pts: &mut dyn Iterator<Item = &(f64, f64, f64)>| {
        let (mut a, mut b) = (
            nalgebra::Matrix3::<f64>::zeros(),
            nalgebra::Vector3::<f64>::zeros(),
        );
        for &(x, y, g) in pts {
            let v = nalgebra::Vector3::new(1.0, x, y);
            a += v * v.transpose();
            b += v * g;
        }
        a.try_inverse().map(|inv| inv * b)
    };
    // Residuals of a background, and the limit beyond which a pixel is not
    // the board: three median deviations, at least three grey levels.
    let limit = |res: &dyn Fn(&(f64, f64, f64)) -> f64| {
        let mut abs: Vec<f64> = ring.iter().map(|p| res(p).abs()).collect();
        abs.sort_unstable_by(f64::total_cmp);
        3.0 * abs.get(abs.len() / 2).copied().unwrap_or(0.0).max(1.0)
    };
    let mut grey: Vec<f64> = ring.iter().map(|p| p.2).collect();
    grey.sort_unstable_by(f64::total_cmp);
    let median = *grey.get(grey.len() / 2)?;
    let flat = |p: &(f64, f64, f64)| p.2 - median;
    let l = limit(&flat);
    let first = fit(&mut ring.iter().filter(|p| flat(p).abs() <= l))?;
    let plane = |p: &(f64, f64, f64)| p.2 - (first[0] + first[1] * p.0 + first[2] * p.1);
    let l = limit(&plane);
    let second = fit(&mut ring.iter().filter(|p| plane(p).abs() <= l)).unwrap_or(first);
    Some([second[0], second[1], second[2]])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The test images are small: let a blob fill a good part of them.
    fn small_image() -> BlobParams {
        BlobParams {
            max_area_frac: 0.5,
            ..BlobParams::default()
        }
    }

    /// Anti-aliased dark ellipse on a light background, by 8x8 supersampling.
    fn ellipse(w: u32, h: u32, c: Point2<f64>, a: f64, b: f64, angle: f64) -> GrayImage {
        let (s, co) = angle.sin_cos();
        GrayImage::from_fn(w, h, |x, y| {
            let mut inside = 0;
            for k in 0..64 {
                let px = x as f64 - 0.5 + ((k % 8) as f64 + 0.5) / 8.0 - c.x;
                let py = y as f64 - 0.5 + ((k / 8) as f64 + 0.5) / 8.0 - c.y;
                let (u, v) = (co * px + s * py, -s * px + co * py);
                if (u / a).powi(2) + (v / b).powi(2) <= 1.0 {
                    inside += 1;
                }
            }
            image::Luma([(220.0 - 180.0 * inside as f64 / 64.0) as u8])
        })
    }

    #[test]
    fn finds_sub_pixel_centres_of_tilted_and_tiny_circles() {
        for &(a, b, tol) in &[(12.0, 7.0, 0.05), (1.6, 1.4, 0.12)] {
            let c = Point2::new(31.37, 28.71);
            let img = ellipse(64, 60, c, a, b, 0.6);
            let blobs = detect_blobs(&img, &small_image());
            assert_eq!(blobs.len(), 1, "{a}x{b}: {blobs:?}");
            let err = (blobs[0].centre - c).norm();
            assert!(err < tol, "{a}x{b}: centre off by {err}");
        }
    }

    #[test]
    fn rejects_rings_and_bars() {
        // A thick ring: its hole makes it far from an ellipse's fill.
        let c = Point2::new(40.0, 40.0);
        let outer = ellipse(80, 80, c, 20.0, 20.0, 0.0);
        let hole = ellipse(80, 80, c, 12.0, 12.0, 0.0);
        let ring = GrayImage::from_fn(80, 80, |x, y| {
            let inner_dark = hole.get_pixel(x, y)[0] < 200;
            if inner_dark {
                image::Luma([220])
            } else {
                *outer.get_pixel(x, y)
            }
        });
        assert!(detect_blobs(&ring, &small_image()).is_empty());
        let bar = ellipse(80, 80, c, 30.0, 2.0, 0.3);
        assert!(detect_blobs(&bar, &small_image()).is_empty());
    }

    #[test]
    fn a_board_shadow_beside_circles_does_not_swallow_them() {
        // Two circles, and a dark square 20 times their size whose
        // equal-area disc reaches over them (as a board's shadow does).
        let (a, b) = (Point2::new(95.3, 35.0), Point2::new(112.2, 35.4));
        let c1 = ellipse(200, 200, a, 2.5, 2.5, 0.0);
        let c2 = ellipse(200, 200, b, 2.5, 2.5, 0.0);
        let img = GrayImage::from_fn(200, 200, |x, y| {
            if (40..160).contains(&x) && (40..160).contains(&y) {
                image::Luma([40])
            } else {
                image::Luma([c1.get_pixel(x, y)[0].min(c2.get_pixel(x, y)[0])])
            }
        });
        let blobs = detect_blobs(&img, &small_image());
        for c in [a, b] {
            assert!(
                blobs.iter().any(|bl| (bl.centre - c).norm() < 0.1),
                "circle at {c:?} lost: {blobs:?}"
            );
        }
    }

    #[test]
    fn light_blobs_on_dark() {
        let c = Point2::new(20.4, 19.8);
        let img = ellipse(40, 40, c, 6.0, 6.0, 0.0);
        let inverted =
            GrayImage::from_fn(40, 40, |x, y| image::Luma([255 - img.get_pixel(x, y)[0]]));
        let p = BlobParams {
            dark: false,
            ..small_image()
        };
        let blobs = detect_blobs(&inverted, &p);
        assert_eq!(blobs.len(), 1);
        assert!((blobs[0].centre - c).norm() < 0.05);
        assert!(detect_blobs(&inverted, &small_image()).is_empty());
    }

    #[test]
    fn a_board_at_full_scale_around_a_circle_is_clipped_and_one_below_is_not() {
        let c = Point2::new(40.0, 40.0);
        for (white, clipped) in [(255u8, true), (240, false)] {
            let img = GrayImage::from_fn(80, 80, |x, y| {
                let d = (x as f64 - c.x).hypot(y as f64 - c.y);
                image::Luma([if d < 10.0 { 20 } else { white }])
            });
            assert_eq!(window_clipped(&img, c, 10.0), clipped, "white {white}");
        }
        // A few hot pixels in the ring are not an overexposed board.
        let mut img = GrayImage::from_fn(80, 80, |x, y| {
            let d = (x as f64 - c.x).hypot(y as f64 - c.y);
            image::Luma([if d < 10.0 { 20 } else { 240 }])
        });
        for x in 55..60 {
            img.put_pixel(x, 40, image::Luma([255]));
        }
        assert!(!window_clipped(&img, c, 10.0));
    }

    #[test]
    fn a_board_darkening_across_a_small_circle_does_not_pull_its_centre() {
        // A tilted board in the ToF image: its return, circles included,
        // falls by a fifth across the circle's window (250 to 200 over 40
        // pixels).
        let c = Point2::new(20.37, 19.71);
        let disc = ellipse(40, 40, c, 3.5, 3.0, 0.3);
        let img = GrayImage::from_fn(40, 40, |x, y| {
            let board = 250.0 - 1.25 * x as f64;
            let cover = (220.0 - disc.get_pixel(x, y)[0] as f64) / 180.0;
            image::Luma([(board * (1.0 - 0.92 * cover)).round() as u8])
        });
        let r = refine_centre(&img, Point2::new(20.0, 20.0), 3.2);
        let r = refine_centre(&img, r, 3.2);
        assert!((r - c).norm() < 0.01, "centre {r} for {c}");
    }
}
