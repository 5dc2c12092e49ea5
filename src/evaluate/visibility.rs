//! How much of the true outlines the image itself shows: the ceilings of
//! the segmentation stages' boundary recall.
//!
//! Mean-shift fuses neighbouring pixels whose modes are closer than hr, so
//! an outline across which the colour steps by less than hr is smoothed
//! away whatever the segmenter does; edge-supported merging removes every
//! boundary that no edge pixel backs. Scored against the truth, the share
//! of outline with a colour step of at least hr, and the share with an edge
//! pixel within the merging tolerance, tell a person tuning hr and t_c on a
//! recording whether missed outlines are the segmenter's or the scene's
//! (the paper: ore "similar to the ground").
//!
//! Pure: truth labels and L\*u\*v\* pixels in, a mask out; shares come from
//! [`super::scene::outline_share`].

use super::scene::TruthObject;
use crate::result::RockClass;
use crate::segment::luv::Luv;
use image::{imageops, Rgb, RgbImage};

/// Picture colours: a true outline pixel the labels found (a boundary
/// within the recall tolerance), one they missed where the image shows a
/// step of hr (the segmenter's miss), one missed where it shows none (the
/// scene's).
pub const FOUND: Rgb<u8> = Rgb([0, 230, 0]);
pub const MISSED_SHOWN: Rgb<u8> = Rgb([255, 210, 0]);
pub const MISSED_HIDDEN: Rgb<u8> = Rgb([255, 0, 60]);

/// Colour is compared between 5x5 means (radius 2): sensor noise alone
/// would otherwise make steps of a few L\*u\*v\* units everywhere.
pub const MEAN_RADIUS_PX: usize = 2;
/// The two sides are sampled 2-4 px from the outline pixel, on opposite
/// sides of it and in different objects: about the 3 px within which
/// boundary recall accepts a predicted boundary.
pub const SIDE_MIN_PX: i64 = 2;
pub const SIDE_MAX_PX: i64 = 4;

/// True outline pixels (as [`super::scene::boundary_mask`] marks them) across
/// which the colour steps by at least `min_step` L\*u\*v\* units: the largest
/// distance between the means of two pixels placed symmetrically about the
/// outline pixel, 2-4 px away, in different true objects.
pub fn colour_step_mask(width: usize, truth: &[u16], luv: &[Luv], min_step: f64) -> Vec<bool> {
    assert_eq!(truth.len(), luv.len(), "truth and image differ in size");
    let h = truth.len() / width.max(1);
    let mean = box_mean(width, h, luv, MEAN_RADIUS_PX);
    let outline = super::scene::boundary_mask(width, truth);
    // Offsets in one half-plane: each pair (p + d, p - d) once.
    let offsets: Vec<(i64, i64)> = (-SIDE_MAX_PX..=SIDE_MAX_PX)
        .flat_map(|dy| (-SIDE_MAX_PX..=SIDE_MAX_PX).map(move |dx| (dx, dy)))
        .filter(|&(dx, dy)| dy > 0 || (dy == 0 && dx > 0))
        .filter(|&(dx, dy)| {
            let r2 = dx * dx + dy * dy;
            (SIDE_MIN_PX * SIDE_MIN_PX..=SIDE_MAX_PX * SIDE_MAX_PX).contains(&r2)
        })
        .collect();
    let min2 = (min_step * min_step) as f32;
    let (wi, hi) = (width as i64, h as i64);
    let mut out = vec![false; truth.len()];
    for (i, o) in out.iter_mut().enumerate() {
        if !outline[i] {
            continue;
        }
        let (x, y) = ((i % width) as i64, (i / width) as i64);
        *o = offsets.iter().any(|&(dx, dy)| {
            let (ax, ay, bx, by) = (x + dx, y + dy, x - dx, y - dy);
            if ax < 0 || ay < 0 || bx < 0 || by < 0 || ax >= wi || bx >= wi || ay >= hi || by >= hi
            {
                return false;
            }
            let (a, b) = ((ay * wi + ax) as usize, (by * wi + bx) as usize);
            truth[a] != truth[b] && dist2(mean[a], mean[b]) >= min2
        });
    }
    out
}

/// The image at half size with the true outline of the rocks (ids > 0)
/// drawn in [`FOUND`], [`MISSED_SHOWN`] or [`MISSED_HIDDEN`]; `found` marks
/// pixels near a predicted boundary, `shown` the outline with a colour step
/// (from [`colour_step_mask`]).
pub fn picture(rgb: &RgbImage, truth: &[u16], found: &[bool], shown: &[bool]) -> RgbImage {
    let (w, h) = rgb.dimensions();
    let (hw, hh) = (w.div_ceil(2), h.div_ceil(2));
    let mut out = imageops::resize(rgb, hw, hh, imageops::FilterType::Triangle);
    let mut px = super::scene::outline_pixels(w as usize, truth, |id| id > 0);
    // Found first, so that a half-size pixel holding both shows the miss.
    px.sort_by_key(|&i| !found[i]);
    for i in px {
        let c = match (found[i], shown[i]) {
            (true, _) => FOUND,
            (false, true) => MISSED_SHOWN,
            (false, false) => MISSED_HIDDEN,
        };
        let (x, y) = ((i % w as usize) as u32 / 2, (i / w as usize) as u32 / 2);
        out.put_pixel(x.min(hw - 1), y.min(hh - 1), c);
    }
    out
}

fn dist2(a: Luv, b: Luv) -> f32 {
    (0..3).map(|k| (a[k] - b[k]) * (a[k] - b[k])).sum()
}

/// Mean over the (2r+1)^2 window, clamped at the borders.
fn box_mean(w: usize, h: usize, px: &[Luv], r: usize) -> Vec<Luv> {
    let span = |i: usize, n: usize| (i.saturating_sub(r), (i + r).min(n - 1));
    let mut rows = vec![[0.0f32; 3]; px.len()];
    for y in 0..h {
        let line = &px[y * w..(y + 1) * w];
        for x in 0..w {
            let (a, b) = span(x, w);
            rows[y * w + x] = mean_of(line[a..=b].iter().copied());
        }
    }
    let mut out = vec![[0.0f32; 3]; px.len()];
    for y in 0..h {
        let (a, b) = span(y, h);
        for x in 0..w {
            out[y * w + x] = mean_of((a..=b).map(|yy| rows[yy * w + x]));
        }
    }
    out
}

fn mean_of(it: impl Iterator<Item = Luv>) -> Luv {
    let (mut s, mut n) = ([0.0f32; 3], 0.0f32);
    for p in it {
        (0..3).for_each(|k| s[k] += p[k]);
        n += 1.0;
    }
    s.map(|v| v / n)
}

/// Shares of true outline, over all objects, ore and piles.
#[derive(Debug, serde::Serialize, Default, Clone, Copy)]
pub struct Shares {
    pub all: Option<f64>,
    pub ore: Option<f64>,
    pub piles: Option<f64>,
}

/// One frame's visibility figures (`outline_visibility`).
#[derive(Debug, Default, Clone, Copy)]
pub struct FrameVisibility {
    /// Outline with a colour step of at least hr across it.
    pub colour_step: Shares,
    /// Outline with an edge pixel within the tolerance.
    pub edge: Shares,
    /// Edge pixels of the frame, at full resolution (an edge-map pixel of a
    /// scale-2 map counts as one).
    pub edge_pixels: usize,
    /// Of those, the share farther than the tolerance from every true
    /// boundary (floor texture, noise, interior facets, pile pieces).
    pub edge_off_outline: Option<f64>,
}

/// What the frames show of the true outlines (`oresight evaluate
/// --outline-visibility`): per-frame shares averaged over the frames.
#[derive(Debug, serde::Serialize)]
pub struct Visibility {
    pub hr: f64,
    pub tolerance_px: usize,
    pub colour_step: Shares,
    pub edge: Shares,
    /// Mean edge pixels per frame.
    pub edge_pixels: f64,
    /// Mean share of edge pixels off every true boundary.
    pub edge_off_outline: Option<f64>,
}

impl Visibility {
    pub fn over(frames: &[FrameVisibility], hr: f64, tolerance_px: usize) -> Visibility {
        let mean = |f: &dyn Fn(&FrameVisibility) -> Option<f64>| {
            let v: Vec<f64> = frames.iter().filter_map(f).collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        Visibility {
            hr,
            tolerance_px,
            colour_step: Shares {
                all: mean(&|f| f.colour_step.all),
                ore: mean(&|f| f.colour_step.ore),
                piles: mean(&|f| f.colour_step.piles),
            },
            edge: Shares {
                all: mean(&|f| f.edge.all),
                ore: mean(&|f| f.edge.ore),
                piles: mean(&|f| f.edge.piles),
            },
            edge_pixels: mean(&|f| Some(f.edge_pixels as f64)).unwrap_or(0.0),
            edge_off_outline: mean(&|f| f.edge_off_outline),
        }
    }
}

/// One frame's shares of true outline with a colour step of at least `hr`
/// and with an edge pixel within `tolerance` px, its edge pixels and how
/// many lie off the true boundaries, and with the predicted labels the
/// picture of what they found.
pub fn outline_visibility(
    rgb: &image::RgbImage,
    truth_labels: &[u16],
    truth: &[TruthObject],
    edges: &crate::segment::edges::EdgeMap,
    hr: f64,
    tolerance: usize,
    pred: Option<&[u16]>,
) -> (FrameVisibility, Option<image::RgbImage>) {
    use super::scene::{near_boundaries, outline_pixels, share_of, BOUNDARY_TOLERANCE_PX};
    let w = rgb.width() as usize;
    let luv = crate::segment::luv::image_to_luv(rgb);
    let step = colour_step_mask(w, truth_labels, &luv, hr);
    let near = crate::segment::merge::near_edges(edges, tolerance, w, truth_labels.len() / w);
    let of_class = |c: RockClass| -> Vec<u16> {
        truth
            .iter()
            .filter(|t| t.class == c)
            .map(|t| t.id as u16)
            .collect()
    };
    let (ore, piles) = (of_class(RockClass::Ore), of_class(RockClass::Pile));
    // Each class's outline once, for both masks.
    let outline = [
        outline_pixels(w, truth_labels, |id| id > 0),
        outline_pixels(w, truth_labels, |id| ore.contains(&id)),
        outline_pixels(w, truth_labels, |id| piles.contains(&id)),
    ];
    let shares = |mask: &[bool]| Shares {
        all: share_of(&outline[0], mask),
        ore: share_of(&outline[1], mask),
        piles: share_of(&outline[2], mask),
    };
    let (edge_pixels, edge_off_outline) = edges_off_boundaries(edges, w, truth_labels, tolerance);
    let pic = pred.map(|p| {
        let found = near_boundaries(w, p, BOUNDARY_TOLERANCE_PX);
        picture(rgb, truth_labels, &found, &step)
    });
    let frame = FrameVisibility {
        colour_step: shares(&step),
        edge: shares(&near),
        edge_pixels,
        edge_off_outline,
    };
    (frame, pic)
}

/// The edge map's pixels and the share of them farther than `tolerance`
/// full-resolution pixels from every boundary of `truth` (a pixel of a
/// scale-s map stands at its block's first full-resolution pixel, so the
/// tolerance grows by s - 1 to cover the block).
fn edges_off_boundaries(
    edges: &crate::segment::edges::EdgeMap,
    width: usize,
    truth: &[u16],
    tolerance: usize,
) -> (usize, Option<f64>) {
    let s = edges.scale;
    let near = super::scene::near_boundaries(width, truth, tolerance + s - 1);
    let height = truth.len() / width;
    let (mut all, mut off) = (0usize, 0usize);
    for (i, _) in edges.chain.iter().enumerate().filter(|(_, &c)| c != 0) {
        let (x, y) = ((i % edges.width) * s, (i / edges.width) * s);
        if x >= width || y >= height {
            continue;
        }
        all += 1;
        off += usize::from(!near[y * width + x]);
    }
    (all, (all > 0).then(|| off as f64 / all as f64))
}

#[cfg(test)]
mod tests {
    use super::super::scene::outline_share;
    use super::*;

    /// A square rock on a floor of L* 50: its left half is L* 60, its right
    /// half L* 53 (a step under hr 6.5 across that part of the outline).
    fn rock() -> (usize, Vec<u16>, Vec<Luv>) {
        let (w, h) = (60, 60);
        let mut truth = vec![0u16; w * h];
        let mut luv = vec![[50.0f32, 0.0, 0.0]; w * h];
        for y in 20..40 {
            for x in 20..40 {
                truth[y * w + x] = 1;
                luv[y * w + x][0] = if x < 30 { 60.0 } else { 53.0 };
            }
        }
        (w, truth, luv)
    }

    #[test]
    fn faint_outline_is_below_hr_and_bright_outline_above() {
        let (w, truth, luv) = rock();
        let rock = |id: u16| id == 1;
        let at = |hr: f64| {
            let m = colour_step_mask(w, &truth, &luv, hr);
            outline_share(w, &truth, &m, rock).unwrap()
        };
        // Every outline shows a step of 3 (the faint half gives 3 exactly).
        assert!(at(2.5) > 0.99, "{}", at(2.5));
        // At hr 6.5 only the bright half and the faint half's corner
        // neighbourhood show: about half the outline.
        let half = at(6.5);
        assert!((0.4..0.6).contains(&half), "{half}");
        // No step reaches 10.
        assert_eq!(at(10.5), 0.0);
    }

    #[test]
    fn picture_tells_found_from_missed_and_shown_from_hidden() {
        let (w, truth, luv) = rock();
        let rgb = RgbImage::from_pixel(w as u32, 60, Rgb([90, 90, 90]));
        let shown = colour_step_mask(w, &truth, &luv, 6.5);
        // Labels that found only the top edge of the rock.
        let found: Vec<bool> = (0..truth.len()).map(|i| i / w <= 20).collect();
        let p = picture(&rgb, &truth, &found, &shown);
        assert_eq!(p.dimensions(), (30, 30));
        // Top edge (y 19/20 -> 9/10), left edge bright, right edge faint.
        assert_eq!(*p.get_pixel(12, 9), FOUND);
        assert_eq!(*p.get_pixel(9, 15), MISSED_SHOWN);
        assert_eq!(*p.get_pixel(19, 15), MISSED_HIDDEN);
        // Away from the outline the image is untouched.
        assert_eq!(*p.get_pixel(2, 2), Rgb([90, 90, 90]));
    }

    #[test]
    fn a_uniform_image_shows_no_outline_and_noise_alone_little() {
        let (w, truth, _) = rock();
        let flat = vec![[40.0f32, 5.0, -5.0]; truth.len()];
        let m = colour_step_mask(w, &truth, &flat, 0.1);
        assert!(m.iter().all(|&b| !b));
        // +-4 L* of pixel noise (a hash, no RNG needed) on the flat image:
        // the 5x5 means keep it under 2 units.
        let noisy: Vec<Luv> = (0..truth.len())
            .map(|i| {
                let n = ((i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 61) as f32 - 3.5;
                [40.0 + n, 5.0, -5.0]
            })
            .collect();
        let share = |step: f64| {
            let m = colour_step_mask(w, &truth, &noisy, step);
            outline_share(w, &truth, &m, |id| id == 1).unwrap()
        };
        assert!(share(2.0) < 0.05, "{}", share(2.0));
        // The noise is there: a step of half a unit shows on some outline.
        assert!(share(0.5) > 0.2, "{}", share(0.5));
    }
}
