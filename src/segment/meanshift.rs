//! Mean-shift filtering in the joint spatial-range domain (Comaniciu & Meer
//! 2002): every pixel's 5-D point (x, y, L, u, v) climbs to the mode of the
//! density under a uniform product kernel, as in EDISON: a sample counts when
//! it lies inside the spatial disc (dx^2 + dy^2 < hs^2) and inside the range
//! ball (|dc| < hr, the L difference counting double while the window's L is
//! above 80). The pixel keeps the range part of its mode; that is the
//! filtered image the region stage groups.
//!
//! Convergence as in EDISON's filter without speed-up: stop when the squared
//! shift falls below 0.01 or after 100 shifts. EDISON measures the *first*
//! shift in bandwidth units (x/hs, L/hr, ...) and every later one in pixels
//! and L*u*v* units, so a pixel whose first shift is under a tenth of the
//! bandwidths moves once and keeps that point as its mode. Following this
//! quirk is what makes exact mode's regions agree with EDISON's: converging
//! such pixels further gave half EDISON's region count before pruning on a
//! textured 640x480 crop. It also spares the fast mode's seeds in flat areas
//! their later steps.

use super::luv::Luv;
use rayon::prelude::*;

pub const EPSILON: f32 = 0.01;
pub const MAX_ITERATIONS: u32 = 100;

/// Bandwidths of the joint domain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bandwidth {
    pub hs: f32,
    pub hr: f32,
}

/// The kernel's window: the bandwidths, and the chord of the spatial disc on
/// each row when the window is centred on a pixel, as every climb's first
/// step is (about two thirds of all steps of the fast mode's seeds).
#[derive(Clone, Debug)]
pub struct Window {
    pub bw: Bandwidth,
    /// Rows above and below the centre the disc can reach.
    r: i64,
    /// (dy, k): on row dy of a pixel-centred disc, the samples at |dx| <= k.
    chords: Vec<(i64, i64)>,
}

impl Window {
    pub fn new(bw: Bandwidth) -> Window {
        let r = bw.hs.ceil() as i64;
        let chords = (-r..=r)
            .filter_map(|dy| {
                let (xa, xb) = chord(bw.hs * bw.hs, dy as f32, 0.0)?;
                (xa <= xb).then_some((dy, xb))
            })
            .collect();
        Window { bw, r, chords }
    }
}

/// The samples strictly inside the disc (|dx| < sqrt(hs^2 - dy^2)) on a row
/// `dy` from a centre at `x`: the first and last column, or `None` when the
/// row misses the disc.
#[inline]
fn chord(hs2: f32, dy: f32, x: f32) -> Option<(i64, i64)> {
    let rem = hs2 - dy * dy;
    if rem <= 0.0 {
        return None;
    }
    let half = rem.sqrt();
    Some((floor_i(x - half) + 1, -floor_i(-(x + half)) - 1))
}

/// The running sums of one window.
#[derive(Default)]
struct Sums {
    s: [f32; 5],
    n: f32,
}

impl Sums {
    /// Adds the samples of row `yy`, columns `xa..=xb` (inside the image),
    /// that lie inside the range ball around `y`. Branch-free, so that the
    /// loop vectorises.
    #[inline]
    fn add_row(
        &mut self,
        row: &[Luv],
        xa: i64,
        xb: i64,
        yy: i64,
        y: &[f32; 5],
        wl: f32,
        inv_r: f32,
    ) {
        let (mut sx, mut s0, mut s1, mut s2, mut cnt) = (0.0f32, 0.0f32, 0.0f32, 0.0f32, 0.0f32);
        for (k, c) in row[xa as usize..=xb as usize].iter().enumerate() {
            let (d0, d1, d2) = (c[0] - y[2], c[1] - y[3], c[2] - y[4]);
            let inside = ((wl * d0 * d0 + d1 * d1 + d2 * d2) * inv_r < 1.0) as u32 as f32;
            sx += inside * k as f32;
            s0 += inside * c[0];
            s1 += inside * c[1];
            s2 += inside * c[2];
            cnt += inside;
        }
        self.s[0] += sx + cnt * xa as f32;
        self.s[1] += cnt * yy as f32;
        self.s[2] += s0;
        self.s[3] += s1;
        self.s[4] += s2;
        self.n += cnt;
    }

    fn mean(&self) -> Option<[f32; 5]> {
        (self.n > 0.0).then(|| self.s.map(|s| s / self.n))
    }
}

/// One mean-shift step from `y`: the mean of the window's samples.
///
/// Rows are cut to the chord of the spatial disc, so only the range ball is
/// tested per sample. `at_pixel` says `y` lies on a pixel centre, where the
/// chords are the window's own table.
#[inline]
fn mean_in_window(
    luv: &[Luv],
    w: usize,
    h: usize,
    y: [f32; 5],
    win: &Window,
    at_pixel: bool,
) -> Option<[f32; 5]> {
    let inv_r = 1.0 / (win.bw.hr * win.bw.hr);
    let wl = if y[2] > 80.0 { 4.0 } else { 1.0 };
    let mut sums = Sums::default();
    let last = w as i64 - 1;
    if at_pixel {
        let (x, yc) = (y[0] as i64, y[1] as i64);
        for &(dy, k) in &win.chords {
            let yy = yc + dy;
            if yy < 0 || yy >= h as i64 {
                continue;
            }
            let (xa, xb) = ((x - k).max(0), (x + k).min(last));
            sums.add_row(&luv[yy as usize * w..][..w], xa, xb, yy, &y, wl, inv_r);
        }
        return sums.mean();
    }
    let hs2 = win.bw.hs * win.bw.hs;
    let yc = floor_i(y[1] + 0.5);
    for yy in (yc - win.r).max(0)..=(yc + win.r).min(h as i64 - 1) {
        let Some((xa, xb)) = chord(hs2, yy as f32 - y[1], y[0]) else {
            continue;
        };
        let (xa, xb) = (xa.max(0), xb.min(last));
        if xa <= xb {
            sums.add_row(&luv[yy as usize * w..][..w], xa, xb, yy, &y, wl, inv_r);
        }
    }
    sums.mean()
}

/// floor() without a libm call: baseline x86-64 has no rounding
/// instruction, and floorf/ceilf calls were a tenth of the climbing time.
#[inline]
fn floor_i(v: f32) -> i64 {
    let t = v as i64;
    t - ((t as f32) > v) as i64
}

/// The converged joint-domain point of the pixel at (x, y).
pub fn climb(luv: &[Luv], w: usize, h: usize, x: usize, y: usize, win: &Window) -> [f32; 5] {
    let bw = win.bw;
    let c = luv[y * w + x];
    let mut p = [x as f32, y as f32, c[0], c[1], c[2]];
    let Some(mut m) = mean_in_window(luv, w, h, p, win, true) else {
        return p;
    };
    let (is, ir) = (1.0 / bw.hs, 1.0 / bw.hr);
    let mut shift: f32 = (0..5)
        .map(|k| ((m[k] - p[k]) * if k < 2 { is } else { ir }).powi(2))
        .sum();
    let mut shifts = 1;
    while shift >= EPSILON && shifts < MAX_ITERATIONS {
        p = m;
        let Some(next) = mean_in_window(luv, w, h, p, win, false) else {
            return p;
        };
        shift = next.iter().zip(&p).map(|(a, b)| (a - b) * (a - b)).sum();
        m = next;
        shifts += 1;
    }
    m
}

/// Filters every pixel (rows in parallel); returns each pixel's mode colour.
pub fn filter(luv: &[Luv], w: usize, h: usize, bw: Bandwidth) -> Vec<Luv> {
    let win = Window::new(bw);
    let mut out = vec![[0.0f32; 3]; luv.len()];
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, o) in row.iter_mut().enumerate() {
            let p = climb(luv, w, h, x, y, &win);
            *o = [p[2], p[3], p[4]];
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The same procedure with every pixel of the image tested against the
    /// kernel: no window, no shortcuts.
    fn brute_force(luv: &[Luv], w: usize, h: usize, bw: Bandwidth) -> Vec<Luv> {
        (0..w * h)
            .map(|i| {
                let c = luv[i];
                let mut p = [(i % w) as f32, (i / w) as f32, c[0], c[1], c[2]];
                for step in 0..MAX_ITERATIONS {
                    let (mut s, mut n) = ([0.0f32; 5], 0);
                    for (j, q) in luv.iter().enumerate() {
                        let v = [(j % w) as f32, (j / w) as f32, q[0], q[1], q[2]];
                        let ds: f32 = (0..2).map(|k| ((v[k] - p[k]) / bw.hs).powi(2)).sum();
                        let wl = if p[2] > 80.0 { 4.0 } else { 1.0 };
                        let dr: f32 = (2..5)
                            .map(|k| {
                                ((v[k] - p[k]) / bw.hr).powi(2) * if k == 2 { wl } else { 1.0 }
                            })
                            .sum();
                        if ds < 1.0 && dr < 1.0 {
                            (0..5).for_each(|k| s[k] += v[k]);
                            n += 1;
                        }
                    }
                    let m = s.map(|v| v / n as f32);
                    // EDISON's first shift is measured in bandwidth units.
                    let unit = |k: usize| match (step, k) {
                        (0, 0 | 1) => bw.hs,
                        (0, _) => bw.hr,
                        _ => 1.0,
                    };
                    let shift: f32 = (0..5).map(|k| ((m[k] - p[k]) / unit(k)).powi(2)).sum();
                    p = m;
                    if shift < EPSILON {
                        break;
                    }
                }
                [p[2], p[3], p[4]]
            })
            .collect()
    }

    #[test]
    fn windowed_filter_matches_brute_force() {
        let (w, h) = (24, 18);
        let luv: Vec<Luv> = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                let step = if x + 0.5 * y > 16.0 { 30.0 } else { 0.0 };
                [
                    40.0 + step + ((i * 7919) % 13) as f32 * 0.4,
                    5.0 + ((i * 104729) % 7) as f32 * 0.3,
                    -3.0 + step * 0.2,
                ]
            })
            .collect();
        let bw = Bandwidth { hs: 3.5, hr: 6.5 };
        let fast = filter(&luv, w, h, bw);
        let slow = brute_force(&luv, w, h, bw);
        for (a, b) in fast.iter().zip(&slow) {
            for k in 0..3 {
                assert!((a[k] - b[k]).abs() < 1e-3, "{a:?} vs {b:?}");
            }
        }
    }
}
