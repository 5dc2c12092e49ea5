//! The fast mode's seeding: only one pixel per f x f block climbs to its
//! mode, not every seed between the first-climbed ones climbs, and every
//! pixel takes the mode of the nearest seed closest to its own colour.

use super::luv::Luv;
use super::meanshift::{self, Bandwidth};
use super::par_rows;
use super::regions;

/// Seed spacing of the fast mode, in pixels of the image the seeds climb on:
/// about 0.86 hs (3 for the half-size image's hs = 3.5), so that a window of
/// radius hs always holds at least two seeds along each axis and every region
/// of `min_region` pixels holds one. Measured on simulated scenes, spacing 2
/// split rocks slightly less (1.21 against 1.38 regions per rock) at 1.4x
/// the time; the edge-supported merging that follows absorbs the difference.
pub fn fast_factor(hs: f64) -> usize {
    ((hs * 0.86).floor() as usize).max(1)
}

/// The filtered image from seeds: only one pixel per f x f block climbs to
/// its mode, with the full bandwidths over all the data (the same kernel as
/// filtering every pixel); every pixel then takes, of the modes of its four
/// nearest seeds, the one closest to its own colour, so that region
/// boundaries stay on the image's own edges. Not every seed climbs either:
/// see `seed_modes`.
///
/// `mean_shift` runs it on the 2x2-averaged image with hs / 2: the kernel's
/// support on the scene is unchanged (what keeps a pale rock apart from the
/// floor; a 4x smaller image with hs / 4 merged them), and averaging four
/// pixels lowers the sensor noise the range kernel sees.
pub fn fast_modes(luv: &[Luv], w: usize, h: usize, hs: f64, hr: f64) -> Vec<Luv> {
    let win = meanshift::Window::new(Bandwidth {
        hs: hs as f32,
        hr: hr as f32,
    });
    let img = meanshift::Planes::new(luv, w, h, &win);
    fast_modes_of(&img, w, h, &win, fast_factor(hs))
}

/// `fast_modes` of an image already in planes (padded for `win`), with
/// one seed per f x f block.
pub fn fast_modes_of(
    img: &meanshift::Planes,
    w: usize,
    h: usize,
    win: &meanshift::Window,
    f: usize,
) -> Vec<Luv> {
    if f == 1 {
        return meanshift::filter_planes(img, w, h, win);
    }
    let (sw, sh) = (w.div_ceil(f), h.div_ceil(f));
    let coarse = seed_modes(w, h, f, img, win, SeedClimbs::Where2x2Disagree);
    // The seed columns (and rows) either side of each pixel, once.
    let nearest = |n: usize, seeds: usize| -> Vec<(usize, usize)> {
        (0..n)
            .map(|x| {
                let fx = ((x as f32 + 0.5) / f as f32 - 0.5).max(0.0);
                let x0 = (fx as usize).min(seeds - 1);
                (x0, (x0 + 1).min(seeds - 1))
            })
            .collect()
    };
    let (cols, rows) = (nearest(w, sw), nearest(h, sh));
    par_rows(w, h, |y| {
        let (y0, y1) = rows[y];
        let (r0, r1) = (&coarse[y0 * sw..][..sw], &coarse[y1 * sw..][..sw]);
        // The four candidate modes of each seed column, channel by channel,
        // so that the four distances of a pixel are computed side by side.
        let packs: Vec<_> = (0..sw)
            .map(|x0| {
                let x1 = (x0 + 1).min(sw - 1);
                let c = [r0[x0], r0[x1], r1[x0], r1[x1]];
                let channel = |k: usize| [c[0][k], c[1][k], c[2][k], c[3][k]];
                (channel(0), channel(1), channel(2))
            })
            .collect();
        let [ol, ou, ov] = img.row(y, w);
        ol.iter()
            .zip(ou)
            .zip(ov)
            .zip(&cols)
            .map(move |(((&ol, &ou), &ov), &(x0, _))| {
                let (l, u, v) = &packs[x0];
                let d: [f32; 4] = std::array::from_fn(|j| {
                    (l[j] - ol).powi(2) + (u[j] - ou).powi(2) + (v[j] - ov).powi(2)
                });
                // The first of equal distances wins, in the order above.
                let mut k = 0;
                for j in 1..4 {
                    if d[j] < d[k] {
                        k = j;
                    }
                }
                [l[k], u[k], v[k]]
            })
    })
}

/// Which of the fast mode's seeds climb.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum SeedClimbs {
    /// Every seed climbs: the reference the skipping is tested against.
    All,
    /// Every other seed along each axis climbs; a seed between them climbs
    /// only where they disagree (see `seed_modes`).
    Where2x2Disagree,
}

/// The modes of the seeds (one per f x f block, at its centre), row-major.
///
/// Most seeds lie in smooth areas, where their climbs end in one mode.
/// So every other seed along each axis climbs first; each seed between
/// them takes their mode without climbing when the two or four around it
/// reached one mode (within the fusion tolerance, so that fusion would
/// join them anyway) and its own pixel lies within hr / 2 of that mode
/// (a small rock between them is not smoothed away); the others climb. On
/// the 2048x1536 compare image 11,040 of the 65,664 seeds between climb,
/// and fast mode took 28-30 ms against 32-38 ms (alternating runs).
pub(super) fn seed_modes(
    w: usize,
    h: usize,
    f: usize,
    img: &meanshift::Planes,
    win: &meanshift::Window,
    which: SeedClimbs,
) -> Vec<Luv> {
    use rayon::prelude::*;
    let (sw, sh) = (w.div_ceil(f), h.div_ceil(f));
    let pos = |sx: usize, sy: usize| ((sx * f + f / 2).min(w - 1), (sy * f + f / 2).min(h - 1));
    let mut modes = vec![[0.0f32; 3]; sw * sh];
    if which == SeedClimbs::All {
        modes.par_chunks_mut(sw).enumerate().for_each(|(sy, row)| {
            let at: Vec<_> = (0..sw).map(|sx| pos(sx, sy)).collect();
            meanshift::climb_all(img, &at, win, row);
        });
        return modes;
    }
    let (cw, ch) = (sw.div_ceil(2), sh.div_ceil(2));
    let mut first = vec![[0.0f32; 3]; cw * ch];
    first.par_chunks_mut(cw).enumerate().for_each(|(cy, row)| {
        let at: Vec<_> = (0..cw).map(|cx| pos(2 * cx, 2 * cy)).collect();
        meanshift::climb_all(img, &at, win, row);
    });
    // The first-climbed seeds either side of seed index s along one axis.
    let around = |s: usize| (s / 2, s.div_ceil(2));
    let hr2 = win.bw.hr * win.bw.hr;
    let climbed = std::sync::atomic::AtomicUsize::new(0);
    modes.par_chunks_mut(sw).enumerate().for_each(|(sy, row)| {
        let ((y0, y1), mut climb) = (around(sy), Vec::new());
        for (sx, out) in row.iter_mut().enumerate() {
            let (x0, x1) = around(sx);
            if sx % 2 == 0 && sy % 2 == 0 {
                *out = first[y0 * cw + x0];
                continue;
            }
            if x1 >= cw || y1 >= ch {
                climb.push(sx);
                continue;
            }
            let m = [
                first[y0 * cw + x0],
                first[y0 * cw + x1],
                first[y1 * cw + x0],
                first[y1 * cw + x1],
            ];
            let one_mode = (0..3).all(|k| {
                let (lo, hi) = m.iter().fold((f32::MAX, f32::MIN), |(lo, hi), c| {
                    (lo.min(c[k]), hi.max(c[k]))
                });
                hi - lo < regions::FUSE_TOLERANCE
            });
            let (px, py) = pos(sx, sy);
            let own = img.at(px, py);
            if one_mode && regions::weighted_dist2(&own, &m[0]) < hr2 / 4.0 {
                *out = m[0];
            } else {
                climb.push(sx);
            }
        }
        climbed.fetch_add(climb.len(), std::sync::atomic::Ordering::Relaxed);
        let at: Vec<_> = climb.iter().map(|&sx| pos(sx, sy)).collect();
        let mut out = vec![[0.0f32; 3]; at.len()];
        meanshift::climb_all(img, &at, win, &mut out);
        for (&sx, m) in climb.iter().zip(out) {
            row[sx] = m;
        }
    });
    tracing::debug!(
        "seeds: {} climbed first, {} of the {} between climbed",
        cw * ch,
        climbed.into_inner(),
        sw * sh - cw * ch
    );
    modes
}
