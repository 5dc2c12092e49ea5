//! Edge detection with embedded confidence (Meer & Georgescu, PAMI 2001, the
//! edge module of EDISON), written from the paper's definitions.
//!
//! Per pixel: the gradient from separable differentiation masks of radius r
//! (binomial smoothing and its derivative: Sobel for r = 1, 5x5 for r = 2);
//! the rank eta, the fraction of the image's pixels with a smaller gradient
//! magnitude; the confidence rho, the correlation of the window's data with
//! the ideal step edge oriented along the gradient. Non-maxima suppression
//! along the gradient leaves one-pixel-wide ridges; hysteresis in the
//! (eta, rho) plane seeds edges above a high curve and extends them,
//! 8-connected, through pixels above a low curve; connected edge pixels form
//! chains, and chains shorter than a minimum length are dropped.
//!
//! Pure: a grey image in, an edge map out.

use crate::raster::neighbours8;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

/// Shape of a decision curve in the (rank, confidence) plane.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CurveKind {
    /// The straight line through (rank, 0) and (0, confidence).
    Line,
    /// eta = rank: magnitude alone decides.
    Vertical,
    /// rho = confidence: confidence alone decides.
    Horizontal,
    /// The quarter ellipse with semi-axes rank and confidence.
    Arc,
    /// Both eta >= rank and rho >= confidence.
    Box,
}

/// A decision curve: a pixel passes when its (eta, rho) lies on or beyond it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Curve {
    pub kind: CurveKind,
    pub rank: f64,
    pub confidence: f64,
}

impl Curve {
    pub const fn new(kind: CurveKind, rank: f64, confidence: f64) -> Curve {
        Curve {
            kind,
            rank,
            confidence,
        }
    }

    pub fn passes(&self, eta: f32, rho: f32) -> bool {
        let (r, c) = (self.rank as f32, self.confidence as f32);
        match self.kind {
            CurveKind::Line => eta * c + rho * r >= r * c,
            CurveKind::Vertical => eta >= r,
            CurveKind::Horizontal => rho >= c,
            CurveKind::Arc => (eta * c).powi(2) + (rho * r).powi(2) >= (r * c).powi(2),
            CurveKind::Box => eta >= r && rho >= c,
        }
    }
}

/// Parameters of the detector. The defaults are EDISON's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeParams {
    /// Radius of the differentiation window (2 = 5x5).
    pub radius: usize,
    /// Ridge pixels below this curve are not edge candidates at all.
    pub nms: Curve,
    /// Seeds of the hysteresis.
    pub high: Curve,
    /// What an edge may grow through.
    pub low: Curve,
    /// Chains shorter than this (pixels) are dropped.
    pub min_length: usize,
}

impl Default for EdgeParams {
    fn default() -> Self {
        EdgeParams {
            radius: 2,
            nms: Curve::new(CurveKind::Arc, 0.5, 0.5),
            high: Curve::new(CurveKind::Box, 0.93, 0.96),
            low: Curve::new(CurveKind::Arc, 0.99, 0.91),
            min_length: 5,
        }
    }
}

/// The edges of one image.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeMap {
    /// Size of the image the edges were detected on.
    pub width: usize,
    pub height: usize,
    /// Full-resolution pixels per edge-map pixel along each axis (1, or 2
    /// when detected on the 2x2-averaged image).
    pub scale: usize,
    /// rho of every ridge pixel (0 elsewhere).
    pub confidence: Vec<f32>,
    /// Chain id per pixel, 1-based; 0 = no edge.
    pub chain: Vec<u32>,
    /// Length in pixels of chain id `k + 1`.
    pub chain_length: Vec<u32>,
    /// The optics' edge spread measured on the image's strongest edges:
    /// sigma, in this map's pixels, of the Gaussian that blurs an ideal
    /// step, integrated over pixels, into them (0: sharp). The confidence
    /// is read relative to such a step.
    pub blur_px: f32,
}

impl EdgeMap {
    pub fn is_edge(&self, i: usize) -> bool {
        self.chain[i] != 0
    }

    pub fn edge_pixels(&self) -> usize {
        self.chain.iter().filter(|&&c| c != 0).count()
    }
}

/// Luminance on the 0-255 scale (Rec. 601 weights).
pub fn grey(img: &image::RgbImage) -> Vec<f32> {
    img.as_raw()
        .par_chunks_exact(3)
        .map(|p| 0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32)
        .collect()
}

/// Luminance of every 2x2 block: the image edges are detected on, with its
/// width and height.
pub fn half_grey(img: &image::RgbImage) -> (Vec<f32>, usize, usize) {
    super::blocks::map_blocks(img, |c| 0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2])
}

/// Smoothing (binomial) and derivative masks of radius r, normalised so that
/// smoothing sums to 1 and a unit ramp differentiates to 1.
fn masks(r: usize) -> (Vec<f32>, Vec<f32>) {
    let n = 2 * r;
    let binom: Vec<f64> = (0..=n)
        .map(|k| (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64))
        .collect();
    let total: f64 = binom.iter().sum();
    let s: Vec<f32> = binom.iter().map(|b| (b / total) as f32).collect();
    let d: Vec<f64> = binom
        .iter()
        .enumerate()
        .map(|(k, b)| (k as f64 - r as f64) * b)
        .collect();
    let ramp: f64 = d
        .iter()
        .enumerate()
        .map(|(k, v)| (k as f64 - r as f64) * v)
        .sum();
    (s, d.iter().map(|v| (v / ramp) as f32).collect())
}

/// Gradient (gx, gy) of every pixel; borders repeat the edge pixel.
fn gradient(g: &[f32], w: usize, h: usize, r: usize) -> (Vec<f32>, Vec<f32>) {
    let (s, d) = masks(r);
    let mut hd = vec![0.0f32; w * h];
    let mut hs = vec![0.0f32; w * h];
    hd.par_chunks_mut(w)
        .zip(hs.par_chunks_mut(w))
        .enumerate()
        .for_each(|(y, (od, os))| {
            let row = &g[y * w..(y + 1) * w];
            // Interior: tap by tap across the row, so each tap is a vector
            // multiply-add over many pixels (every pixel still sums its
            // taps in order k = 0..=2r, the same bits as one at a time).
            if w > 2 * r {
                let inner = w - 2 * r;
                let (id, is) = (&mut od[r..r + inner], &mut os[r..r + inner]);
                id.fill(0.0);
                is.fill(0.0);
                for k in 0..=2 * r {
                    let (dk, sk) = (d[k], s[k]);
                    let src = &row[k..k + inner];
                    for ((a, b), &v) in id.iter_mut().zip(is.iter_mut()).zip(src) {
                        *a += dk * v;
                        *b += sk * v;
                    }
                }
            }
            // The borders repeat the edge pixel.
            for x in (0..w).filter(|&x| x < r || x + r >= w) {
                let (mut a, mut b) = (0.0, 0.0);
                for k in 0..=2 * r {
                    let xx = (x + k).saturating_sub(r).min(w - 1);
                    a += d[k] * row[xx];
                    b += s[k] * row[xx];
                }
                od[x] = a;
                os[x] = b;
            }
        });
    let mut gx = vec![0.0f32; w * h];
    let mut gy = vec![0.0f32; w * h];
    gx.par_chunks_mut(w)
        .zip(gy.par_chunks_mut(w))
        .enumerate()
        .for_each(|(y, (ox, oy))| {
            for k in 0..=2 * r {
                let yy = (y + k).saturating_sub(r).min(h - 1);
                let (rd, rs) = (&hd[yy * w..(yy + 1) * w], &hs[yy * w..(yy + 1) * w]);
                let (sk, dk) = (s[k], d[k]);
                for (((a, b), &p), &q) in ox.iter_mut().zip(oy.iter_mut()).zip(rd).zip(rs) {
                    *a += sk * p;
                    *b += dk * q;
                }
            }
        });
    (gx, gy)
}

/// eta of every magnitude: the share of pixels with a smaller magnitude, on
/// a 4096-bin histogram of the image's magnitudes.
fn ranks(mag: &[f32]) -> impl Fn(f32) -> f32 + '_ {
    const BINS: usize = 4096;
    let max = mag.iter().copied().fold(0.0f32, f32::max).max(1e-6);
    let scale = (BINS - 1) as f32 / max;
    let hist = mag
        .par_chunks(1 << 16)
        .map(|c| {
            let mut h = vec![0u32; BINS];
            for &m in c {
                h[(m * scale) as usize] += 1;
            }
            h
        })
        .reduce(
            || vec![0u32; BINS],
            |mut a, b| {
                a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
                a
            },
        );
    let n = mag.len() as f32;
    let mut below = vec![0.0f32; BINS];
    let mut acc = 0u64;
    for (b, &c) in hist.iter().enumerate() {
        below[b] = acc as f32 / n;
        acc += c as u64;
    }
    move |m| below[((m * scale) as usize).min(BINS - 1)]
}

/// Ideal step templates for rho, precomputed for `BINS` gradient directions
/// and the three step positions: each centred and of unit length, so rho is
/// a dot product with the window's data divided by the data's spread.
struct StepTemplates {
    r: usize,
    n: usize,
    data: Vec<f32>,
}

impl StepTemplates {
    const BINS: usize = 256;
    const SHIFTS: [f32; 3] = [-0.5, 0.0, 0.5];

    fn new(r: usize) -> StepTemplates {
        let side = 2 * r + 1;
        let n = side * side;
        let mut data = Vec::with_capacity(Self::BINS * 3 * n);
        for b in 0..Self::BINS {
            let theta = (b as f32 + 0.5) * std::f32::consts::TAU / Self::BINS as f32;
            let (ux, uy) = (theta.cos(), theta.sin());
            for shift in Self::SHIFTS {
                let t: Vec<f32> = (0..n)
                    .map(|k| {
                        let (dx, dy) = ((k % side) as f32 - r as f32, (k / side) as f32 - r as f32);
                        let p = dx * ux + dy * uy - shift;
                        if p > 1e-4 {
                            1.0
                        } else if p < -1e-4 {
                            -1.0
                        } else {
                            0.0
                        }
                    })
                    .collect();
                let mean = t.iter().sum::<f32>() / n as f32;
                let norm = t
                    .iter()
                    .map(|v| (v - mean) * (v - mean))
                    .sum::<f32>()
                    .sqrt();
                data.extend(
                    t.iter()
                        .map(|v| if norm > 0.0 { (v - mean) / norm } else { 0.0 }),
                );
            }
        }
        StepTemplates { r, n, data }
    }

    /// The median rho these templates give ideal data: a straight edge of
    /// cross-section `profile` (a function of the signed distance, px),
    /// each pixel the mean over its area (4x4 samples), at 32 directions
    /// and 8 positions within a pixel.
    fn ideal_rho(&self, profile: impl Fn(f32) -> f32) -> f32 {
        let (r, n) = (self.r as f32, self.n);
        let side = 2 * self.r + 1;
        let mut rho = Vec::with_capacity(32 * 8);
        for b in (0..Self::BINS).step_by(Self::BINS / 32) {
            let theta = (b as f32 + 0.5) * std::f32::consts::TAU / Self::BINS as f32;
            let (ux, uy) = (theta.cos(), theta.sin());
            for o in 0..8 {
                let at = -0.5 + (o as f32 + 0.5) / 8.0;
                let data: Vec<f32> = (0..n)
                    .map(|k| {
                        let (dx, dy) = ((k % side) as f32 - r, (k / side) as f32 - r);
                        (0..16)
                            .map(|q| {
                                let sx = dx - 0.375 + 0.25 * (q % 4) as f32;
                                let sy = dy - 0.375 + 0.25 * (q / 4) as f32;
                                profile(sx * ux + sy * uy - at)
                            })
                            .sum::<f32>()
                            / 16.0
                    })
                    .collect();
                let mean = data.iter().sum::<f32>() / n as f32;
                let norm = data
                    .iter()
                    .map(|v| (v - mean) * (v - mean))
                    .sum::<f32>()
                    .sqrt();
                let base = b * 3 * n;
                let best = (0..3)
                    .map(|s| {
                        let t = &self.data[base + s * n..base + (s + 1) * n];
                        t.iter()
                            .zip(&data)
                            .map(|(a, v)| a * (v - mean))
                            .sum::<f32>()
                            .abs()
                    })
                    .fold(0.0f32, f32::max);
                rho.push(if norm > 0.0 { best / norm } else { 0.0 });
            }
        }
        let mid = rho.len() / 2;
        *rho.select_nth_unstable_by(mid, f32::total_cmp).1
    }

    fn bin(u: (f32, f32)) -> usize {
        // fast_atan2 is within [-pi, pi]: one add wraps it, where
        // rem_euclid is a libm call per ridge pixel.
        let a = fast_atan2(u.1, u.0);
        let a = if a < 0.0 {
            a + std::f32::consts::TAU
        } else {
            a
        };
        ((a / std::f32::consts::TAU * Self::BINS as f32) as usize).min(Self::BINS - 1)
    }
}

/// The cross-section of a unit step blurred by a Gaussian of `blur` px, at
/// signed distance p: erf, or the sign for a sharp step.
fn step_profile(blur: f32) -> impl Fn(f32) -> f32 {
    let k = if blur > 0.0 {
        1.0 / (blur * std::f32::consts::SQRT_2)
    } else {
        0.0
    };
    move |p| if k > 0.0 { erf(p * k) } else { p.signum() }
}

/// The error function within 1.5e-7 (Abramowitz and Stegun 7.1.26).
fn erf(x: f32) -> f32 {
    let t = 1.0 / (1.0 + 0.327_591_1 * x.abs() as f64);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let y = 1.0 - poly * (-(x as f64) * x as f64).exp();
    (y.copysign(x as f64)) as f32
}

/// atan2 within 0.0015 rad (a sixteenth of a template bin), without libm:
/// a polynomial on the octant, then the quadrant.
fn fast_atan2(y: f32, x: f32) -> f32 {
    use std::f32::consts::{FRAC_PI_2, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let (num, den) = if ax >= ay { (ay, ax) } else { (ax, ay) };
    if den == 0.0 {
        return 0.0;
    }
    let t = num / den;
    let t2 = t * t;
    // Minimax-style fit of atan on [0, 1].
    let mut a = t
        * (0.999_866
            + t2 * (-0.330_299_5 + t2 * (0.180_141 + t2 * (-0.085_133 + t2 * 0.020_835_1))));
    if ay > ax {
        a = FRAC_PI_2 - a;
    }
    if x < 0.0 {
        a = PI - a;
    }
    if y < 0.0 {
        -a
    } else {
        a
    }
}

/// rho at (x, y): the largest |correlation| between the window's data and an
/// ideal step across the gradient direction (ux, uy), the step passing
/// through the pixel's centre or half a pixel either side. The half-pixel
/// steps matter: after non-maxima suppression a sharp edge between two
/// pixels sits on one of them, and a centred template would score it 0.91.
/// `vals` is scratch for the window's data (`templates.n` values).
/// The window's data sits in a fixed-size array (`N` = (2R + 1)^2), so its
/// loops are unrolled and the rows are copied without a memcpy call each.
fn step_confidence(
    g: &[f32],
    (w, h): (usize, usize),
    (x, y): (usize, usize),
    r: usize,
    u: (f32, f32),
    templates: &StepTemplates,
) -> f32 {
    let at = (x, y);
    match r {
        1 => confidence_in::<1, 9>(g, w, h, at, u, templates),
        2 => confidence_in::<2, 25>(g, w, h, at, u, templates),
        3 => confidence_in::<3, 49>(g, w, h, at, u, templates),
        4 => confidence_in::<4, 81>(g, w, h, at, u, templates),
        _ => confidence_in::<5, 121>(g, w, h, at, u, templates),
    }
}

#[inline(always)]
fn confidence_in<const R: usize, const N: usize>(
    g: &[f32],
    w: usize,
    h: usize,
    (x, y): (usize, usize),
    u: (f32, f32),
    templates: &StepTemplates,
) -> f32 {
    debug_assert_eq!(templates.n, N);
    let (r, n, side) = (R, N, 2 * R + 1);
    let mut vals = [0.0f32; N];
    if x >= r && y >= r && x + r < w && y + r < h {
        for (dy, out) in vals.chunks_exact_mut(side).enumerate() {
            let row = (y + dy - r) * w + x - r;
            for (o, &v) in out.iter_mut().zip(&g[row..row + side]) {
                *o = v;
            }
        }
    } else {
        for (k, o) in vals.iter_mut().enumerate() {
            let (dx, dy) = ((k % side) as i64 - r as i64, (k / side) as i64 - r as i64);
            let yy = (y as i64 + dy).clamp(0, h as i64 - 1) as usize;
            let xx = (x as i64 + dx).clamp(0, w as i64 - 1) as usize;
            *o = g[yy * w + xx];
        }
    }
    let v = &vals;
    // Templates are centred, so the data's mean drops out of the dots, and
    // the sum and the three dots go through the window together: four
    // chains of additions side by side instead of one after another (each
    // in the same order as alone, so the same bits).
    let base = StepTemplates::bin(u) * 3 * n;
    let t = &templates.data[base..base + 3 * n];
    let (t0, t1, t2) = (&t[..n], &t[n..2 * n], &t[2 * n..]);
    let (mut sum, mut dots) = (0.0f32, [0.0f32; 3]);
    for k in 0..n {
        let a = v[k];
        sum += a;
        dots[0] += a * t0[k];
        dots[1] += a * t1[k];
        dots[2] += a * t2[k];
    }
    let mean = sum / n as f32;
    let norm_a = v
        .iter()
        .map(|a| (a - mean) * (a - mean))
        .sum::<f32>()
        .sqrt();
    if norm_a < 1e-3 {
        return 0.0;
    }
    let best = dots.iter().fold(0.0f32, |b, d| b.max(d.abs()));
    (best / norm_a).min(1.0)
}

/// Detects the edges of a grey image (`w` x `h`, values on any scale).
pub fn detect(g: &[f32], w: usize, h: usize, p: &EdgeParams) -> EdgeMap {
    assert_eq!(g.len(), w * h, "grey image is w x h");
    let r = p.radius.clamp(1, 5);
    let (gx, gy) = gradient(g, w, h, r);
    let mag: Vec<f32> = gx
        .par_iter()
        .zip(&gy)
        .map(|(a, b)| (a * a + b * b).sqrt())
        .collect();
    let eta = ranks(&mag);
    let ridge = ridges(&mag, &gx, &gy, w, h);
    let grad = Gradients {
        g,
        w,
        h,
        r,
        gx: &gx,
        gy: &gy,
        mag: &mag,
    };
    let templates = StepTemplates::new(r);
    let blur_px = edge_spread(grad, &ridge, &eta);
    let scale = ConfidenceScale::new(&templates, blur_px);
    let (class, confidence) = candidates(grad, &ridge, &eta, &templates, scale, p);
    let keep = hysteresis(&class, w, h);
    let chain = chains(&keep, w, h, p.min_length);
    let (chain, chain_length) = split_at_junctions(&chain, w, h);
    EdgeMap {
        width: w,
        height: h,
        scale: 1,
        confidence,
        chain,
        chain_length,
        blur_px,
    }
}

/// The optics' edge spread, measured on the image's own strongest edges
/// (ridge pixels in the top 3% of magnitude, at most 2048 of them, evenly
/// spread through the image). The masks of radius 1 and 2 average the
/// slope over different widths, so the ratio of their magnitudes tells a
/// sharp step from a soft one whatever its height: the median squared
/// ratio of the sample, read through `spread_of_ratio`, in pixels of `g`.
fn edge_spread(grad: Gradients, ridge: &[bool], eta: &(impl Fn(f32) -> f32 + Sync)) -> f32 {
    const SAMPLE: usize = 2048;
    let strong: Vec<usize> = (0..ridge.len())
        .into_par_iter()
        .filter(|&i| ridge[i] && eta(grad.mag[i]) >= 0.97)
        .collect();
    let stride = strong.len().div_ceil(SAMPLE).max(1);
    let (m1, m2) = (masks(1), masks(2));
    let mut ratios: Vec<f32> = strong
        .par_iter()
        .step_by(stride)
        .map(|&i| {
            let (x, y) = (i % grad.w, i / grad.w);
            let m1 = magnitude_at(grad.g, grad.w, grad.h, (x, y), &m1);
            let m2 = magnitude_at(grad.g, grad.w, grad.h, (x, y), &m2);
            (m1 / m2.max(1e-6)).powi(2)
        })
        .collect();
    if ratios.is_empty() {
        return 0.0;
    }
    let mid = ratios.len() / 2;
    spread_of_ratio(*ratios.select_nth_unstable_by(mid, f32::total_cmp).1)
}

/// The blur sigma (px) of an ideal step whose squared magnitude ratio,
/// radius-1 masks over radius-2 masks, is `r2`: read off the masks' own
/// response to steps blurred by 0 to 3 px and integrated over pixels
/// (averaged over where the step falls within its pixel), by linear
/// interpolation. A sharp step gives 0; a ratio beyond the table's ends
/// gives its end.
fn spread_of_ratio(r2: f32) -> f32 {
    static TABLE: OnceLock<Vec<(f32, f32)>> = OnceLock::new();
    let table = TABLE.get_or_init(|| {
        (0..=60)
            .map(|k| {
                let sigma = k as f32 * 0.05;
                (sigma, step_ratio(sigma))
            })
            .collect()
    });
    // The ratio falls as the blur grows.
    if r2 >= table[0].1 {
        return 0.0;
    }
    for pair in table.windows(2) {
        let ((s0, q0), (s1, q1)) = (pair[0], pair[1]);
        if r2 >= q1 {
            return s0 + (s1 - s0) * (q0 - r2) / (q0 - q1);
        }
    }
    table[table.len() - 1].0
}

/// The squared ratio of the radius-1 to the radius-2 derivative of a unit
/// step blurred by `sigma`, each pixel the mean over its width, at the
/// pixel nearest the step; the mean over eight step positions in a pixel.
fn step_ratio(sigma: f32) -> f32 {
    let profile = step_profile(sigma);
    let value = |x: f32, at: f32| -> f32 {
        (0..16)
            .map(|k| profile(x - 0.5 + (k as f32 + 0.5) / 16.0 - at))
            .sum::<f32>()
            / 16.0
    };
    let (d1, d2) = (masks(1).1, masks(2).1);
    let slope = |r: usize, at: f32| -> f32 {
        let d = if r == 1 { &d1 } else { &d2 };
        (0..=2 * r)
            .map(|k| d[k] * value(k as f32 - r as f32, at))
            .sum()
    };
    (0..8)
        .map(|k| {
            let at = -0.5 + (k as f32 + 0.5) / 8.0;
            (slope(1, at) / slope(2, at)).powi(2)
        })
        .sum::<f32>()
        / 8.0
}

/// The gradient magnitude at one pixel with the smoothing and derivative
/// masks (`masks`) of one radius (borders repeat the edge pixel, as
/// `gradient` does).
fn magnitude_at(
    g: &[f32],
    w: usize,
    h: usize,
    (x, y): (usize, usize),
    (s, d): &(Vec<f32>, Vec<f32>),
) -> f32 {
    let r = s.len() / 2;
    let at = |dx: usize, dy: usize| {
        let xx = (x + dx).saturating_sub(r).min(w - 1);
        let yy = (y + dy).saturating_sub(r).min(h - 1);
        g[yy * w + xx]
    };
    let (mut gx, mut gy) = (0.0f32, 0.0f32);
    for j in 0..=2 * r {
        for i in 0..=2 * r {
            let v = at(i, j);
            gx += d[i] * s[j] * v;
            gy += s[i] * d[j] * v;
        }
    }
    (gx * gx + gy * gy).sqrt()
}

/// How the step confidence is read through optics of spread `blur`: the
/// affine map that keeps a linear ramp's rho (shading, not an edge) where
/// it is and takes an ideal step blurred by `blur` to the rho of a sharp
/// one (both integrated over pixels, as a sensor sees them). Through a
/// sharp lens it is the identity, EDISON's confidence; through a soft one
/// a real edge scores as it would through a sharp one, so the decision
/// curves keep their meaning, while ramps score no higher than before.
#[derive(Clone, Copy, Debug)]
struct ConfidenceScale {
    ramp: f32,
    sharp: f32,
    soft: f32,
}

impl ConfidenceScale {
    fn new(templates: &StepTemplates, blur: f32) -> ConfidenceScale {
        // A ramp's and a sharp step's rho depend on the radius alone.
        static REFERENCES: [OnceLock<(f32, f32)>; 6] = [const { OnceLock::new() }; 6];
        let (ramp, sharp) = *REFERENCES[templates.r.min(5)].get_or_init(|| {
            (
                templates.ideal_rho(|p| p),
                templates.ideal_rho(step_profile(0.0)),
            )
        });
        let soft = if blur > 0.0 {
            templates.ideal_rho(step_profile(blur))
        } else {
            sharp
        };
        ConfidenceScale { ramp, sharp, soft }
    }

    fn read(&self, rho: f32) -> f32 {
        if self.soft >= self.sharp || self.soft <= self.ramp {
            return rho;
        }
        (self.ramp + (rho - self.ramp) * (self.sharp - self.ramp) / (self.soft - self.ramp))
            .clamp(0.0, 1.0)
    }
}

/// The grey image and its gradient, as the detector's steps read them.
#[derive(Clone, Copy)]
struct Gradients<'a> {
    g: &'a [f32],
    w: usize,
    h: usize,
    /// Radius of the differentiation window.
    r: usize,
    gx: &'a [f32],
    gy: &'a [f32],
    mag: &'a [f32],
}

/// Ridges: local maxima of the magnitude along the gradient.
fn ridges(mag: &[f32], gx: &[f32], gy: &[f32], w: usize, h: usize) -> Vec<bool> {
    let mut ridge = vec![false; w * h];
    ridge.par_chunks_mut(w).enumerate().for_each(|(y, out)| {
        if y == 0 || y + 1 >= h {
            return; // the window has no neighbour row: no ridge on the rim
        }
        for (x, is_ridge) in out.iter_mut().enumerate().take(w.saturating_sub(1)).skip(1) {
            let i = y * w + x;
            let m = mag[i];
            if m <= 1e-6 {
                continue;
            }
            // The magnitude one step along the gradient and one step back,
            // interpolated between the two neighbours the ray passes
            // (Canny's scheme: the step is one pixel on the dominant axis).
            let (ux, uy) = (gx[i], gy[i]);
            let (ax, ay) = (ux.abs(), uy.abs());
            let (sx, sy) = (
                if ux >= 0.0 { 1 } else { -1 },
                if uy >= 0.0 { 1 } else { -1 },
            );
            let at = |dx: i64, dy: i64| mag[(i as i64 + dy * w as i64 + dx) as usize];
            let (ahead, behind) = if ax >= ay {
                let t = ay / ax;
                (
                    (1.0 - t) * at(sx, 0) + t * at(sx, sy),
                    (1.0 - t) * at(-sx, 0) + t * at(-sx, -sy),
                )
            } else {
                let t = ax / ay;
                (
                    (1.0 - t) * at(0, sy) + t * at(sx, sy),
                    (1.0 - t) * at(0, -sy) + t * at(-sx, -sy),
                )
            };
            // Strict on one side: of two equal neighbours across a sharp
            // step, exactly one is kept.
            *is_ridge = m > ahead && m >= behind;
        }
    });
    ridge
}

/// Each ridge pixel's class (0 = not an edge candidate, 1 = weak: above
/// the low curve, 2 = strong) and confidence, from its rank and its step
/// confidence.
fn candidates(
    grad: Gradients,
    ridge: &[bool],
    eta: &(impl Fn(f32) -> f32 + Sync),
    templates: &StepTemplates,
    scale: ConfidenceScale,
    p: &EdgeParams,
) -> (Vec<u8>, Vec<f32>) {
    let Gradients {
        g,
        w,
        h,
        r,
        gx,
        gy,
        mag,
    } = grad;
    let mut class = vec![0u8; w * h];
    let mut confidence = vec![0.0f32; w * h];
    class
        .par_chunks_mut(w)
        .zip(confidence.par_chunks_mut(w))
        .enumerate()
        .for_each(|(y, (cls, conf))| {
            for x in 0..w {
                let i = y * w + x;
                if !ridge[i] {
                    continue;
                }
                let m = mag[i];
                let u = (gx[i] / m, gy[i] / m);
                // Interpolated suppression can leave two ridge pixels side
                // by side where an oblique edge crosses a pixel boundary;
                // along the normal's dominant axis only the larger stays, so
                // lines are one pixel wide.
                let (lo, hi) = if u.0.abs() >= u.1.abs() {
                    ((x > 0).then(|| i - 1), (x + 1 < w).then(|| i + 1))
                } else {
                    ((y > 0).then(|| i - w), (y + 1 < h).then(|| i + w))
                };
                // Ties go to the pixel before (left or above).
                let beaten = |j: Option<usize>, tie_wins: bool| {
                    j.is_some_and(|j| ridge[j] && (mag[j] > m || (mag[j] == m && tie_wins)))
                };
                if beaten(lo, true) || beaten(hi, false) {
                    continue;
                }
                let e = eta(m);
                if !p.nms.passes(e, 1.0) {
                    continue;
                }
                let rho = scale.read(step_confidence(g, (w, h), (x, y), r, u, templates));
                conf[x] = rho;
                if !p.nms.passes(e, rho) {
                    continue;
                }
                cls[x] = if p.high.passes(e, rho) {
                    2
                } else if p.low.passes(e, rho) {
                    1
                } else {
                    0
                };
            }
        });
    (class, confidence)
}

/// Hysteresis: the candidates reached from strong pixels through
/// 8-connected weak ones.
fn hysteresis(class: &[u8], w: usize, h: usize) -> Vec<bool> {
    // The serial passes below visit only the pixels that matter (a few
    // percent of the image), listed in parallel and in index order, rather
    // than scanning every pixel for them.
    let strong = indices_where(w * h, |i| class[i] == 2);
    let mut keep = vec![false; w * h];
    let mut stack = Vec::new();
    for start in strong {
        if keep[start] {
            continue;
        }
        keep[start] = true;
        stack.push(start);
        while let Some(i) = stack.pop() {
            for j in neighbours8(i, w, h) {
                if !keep[j] && class[j] > 0 {
                    keep[j] = true;
                    stack.push(j);
                }
            }
        }
    }
    keep
}

/// Chains: 8-connected edge pixels numbered 1.. in raster order of their
/// first pixel; chains shorter than `min_length` are dropped (0).
fn chains(keep: &[bool], w: usize, h: usize, min_length: usize) -> Vec<u32> {
    let mut stack = Vec::new();
    let mut chain = vec![0u32; w * h];
    let mut chain_length = Vec::new();
    let mut members = Vec::new();
    for start in indices_where(w * h, |i| keep[i]) {
        if chain[start] != 0 {
            continue;
        }
        let id = chain_length.len() as u32 + 1;
        members.clear();
        chain[start] = id;
        stack.push(start);
        while let Some(i) = stack.pop() {
            members.push(i);
            for j in neighbours8(i, w, h) {
                if keep[j] && chain[j] == 0 {
                    chain[j] = id;
                    stack.push(j);
                }
            }
        }
        if members.len() < min_length {
            for &i in &members {
                chain[i] = u32::MAX;
            }
        } else {
            chain_length.push(members.len() as u32);
        }
    }
    chain.par_iter_mut().for_each(|c| {
        if *c == u32::MAX {
            *c = 0;
        }
    });
    chain
}

/// Chains as the paper's edge lists: connected edge pixels are cut at
/// junctions (pixels with three or more edge neighbours that are not
/// neighbours of each other), so a network of cracks or a pile's pieces
/// gives many chains, not one component. Junction pixels join the longest
/// chain they touch.
fn split_at_junctions(edge: &[u32], w: usize, h: usize) -> (Vec<u32>, Vec<u32>) {
    let is_edge = |i: usize| edge[i] != 0;
    // A junction has three or more 8-neighbours in separate 4-connected
    // runs around it (crossing number >= 3).
    let junction: Vec<bool> = (0..w * h)
        .into_par_iter()
        .map(|i| {
            if !is_edge(i) {
                return false;
            }
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            let ring = [
                (1, 0),
                (1, 1),
                (0, 1),
                (-1, 1),
                (-1, 0),
                (-1, -1),
                (0, -1),
                (1, -1),
            ];
            let on: [bool; 8] = ring.map(|(dx, dy)| {
                let (u, v) = (x + dx, y + dy);
                u >= 0
                    && v >= 0
                    && u < w as i64
                    && v < h as i64
                    && is_edge(v as usize * w + u as usize)
            });
            let runs = (0..8).filter(|&k| on[k] && !on[(k + 7) % 8]).count();
            runs >= 3
        })
        .collect();
    let mut chain = vec![0u32; w * h];
    let mut lengths: Vec<u32> = Vec::new();
    let mut stack = Vec::new();
    let edges = indices_where(w * h, is_edge);
    for &start in &edges {
        if junction[start] || chain[start] != 0 {
            continue;
        }
        let id = lengths.len() as u32 + 1;
        let mut len = 0;
        chain[start] = id;
        stack.push(start);
        while let Some(i) = stack.pop() {
            len += 1;
            for j in neighbours8(i, w, h) {
                // No diagonal step past the corner of another edge pixel:
                // that would walk around a junction instead of stopping.
                let (a, b) = (i / w * w + j % w, j / w * w + i % w);
                let corner_cut = a != i && a != j && (is_edge(a) || is_edge(b));
                if is_edge(j) && !junction[j] && chain[j] == 0 && !corner_cut {
                    chain[j] = id;
                    stack.push(j);
                }
            }
        }
        lengths.push(len);
    }
    for &i in &edges {
        if junction[i] {
            let best = neighbours8(i, w, h)
                .map(|j| chain[j])
                .filter(|&c| c != 0)
                .max_by_key(|&c| lengths[c as usize - 1]);
            match best {
                Some(c) => {
                    chain[i] = c;
                    lengths[c as usize - 1] += 1;
                }
                None => {
                    lengths.push(1);
                    chain[i] = lengths.len() as u32;
                }
            }
        }
    }
    (chain, lengths)
}

/// The indices `i < n` where `pred(i)`, ascending; found in parallel.
fn indices_where(n: usize, pred: impl Fn(usize) -> bool + Sync) -> Vec<usize> {
    const BLOCK: usize = 1 << 14;
    let blocks: Vec<Vec<usize>> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            (b * BLOCK..((b + 1) * BLOCK).min(n))
                .filter(|&i| pred(i))
                .collect()
        })
        .collect();
    blocks.concat()
}

/// The edge map as a grey image for people, at full resolution (`w` x `h`):
/// edge pixels at their confidence (brighter = more confident, at least 64
/// so weak edges stay visible), everything else black.
pub fn to_image(e: &EdgeMap, w: u32, h: u32) -> image::GrayImage {
    let mut img = image::GrayImage::new(w, h);
    for (x, y, p) in img.enumerate_pixels_mut() {
        let (ex, ey) = (x as usize / e.scale, y as usize / e.scale);
        if ex < e.width && ey < e.height {
            let i = ey * e.width + ex;
            if e.is_edge(i) {
                p.0[0] = (64.0 + 191.0 * e.confidence[i]).round() as u8;
            }
        }
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A step of 100 grey levels along the line through the image centre
    /// at `angle`, with noise of `noise` levels.
    fn step(w: usize, h: usize, angle: f32, noise: f32, seed: u64) -> Vec<f32> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let (c, s) = (angle.cos(), angle.sin());
        let (cx, cy) = (w as f32 / 2.0 + 0.25, h as f32 / 2.0 + 0.25);
        (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32 - cx, (i / w) as f32 - cy);
                let v = if x * c + y * s > 0.0 { 150.0 } else { 50.0 };
                v + rng.gen_range(-noise..=noise)
            })
            .collect()
    }

    #[test]
    fn masks_are_sobel_for_radius_one_and_normalised() {
        let (s, d) = masks(1);
        assert_eq!(s, vec![0.25, 0.5, 0.25]);
        assert_eq!(d, vec![-0.5, 0.0, 0.5]);
        let (s, d) = masks(2);
        assert!((s.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        let ramp: f32 = d
            .iter()
            .enumerate()
            .map(|(k, v)| (k as f32 - 2.0) * v)
            .sum();
        assert!((ramp - 1.0).abs() < 1e-6, "{d:?}");
    }

    #[test]
    fn step_edges_give_one_pixel_lines_of_high_confidence_at_any_orientation() {
        let (w, h) = (64, 64);
        for deg in [0.0f32, 30.0, 45.0, 60.0, 90.0, 135.0] {
            let g = step(w, h, deg.to_radians(), 0.0, 1);
            let e = detect(&g, w, h, &EdgeParams::default());
            // Along the normal's dominant axis, every row (or column) away
            // from the border crosses the edge in exactly one pixel, near
            // the true line, with confidence near 1.
            let (c, s) = (deg.to_radians().cos(), deg.to_radians().sin());
            let along_rows = c.abs() >= s.abs();
            for k in 8..56 {
                // Where the line x c + y s = centre meets row/column k.
                let centre = 32.25 * (c + s);
                let at = if along_rows {
                    (centre - (k as f32 + 0.0) * s) / c
                } else {
                    (centre - k as f32 * c) / s
                };
                if !(8.0..56.0).contains(&at) {
                    continue;
                }
                let hits: Vec<usize> = (0..64)
                    .map(|j| if along_rows { k * w + j } else { j * w + k })
                    .filter(|&i| e.is_edge(i))
                    .collect();
                assert_eq!(
                    hits.len(),
                    1,
                    "{deg} deg, line {k}: {} edge pixels",
                    hits.len()
                );
                let j = if along_rows { hits[0] % w } else { hits[0] / w };
                assert!(
                    (j as f32 - at).abs() <= 1.5,
                    "{deg} deg, line {k}: edge at {j}, true {at:.1}"
                );
                assert!(
                    e.confidence[hits[0]] > 0.9,
                    "{deg} deg: confidence {}",
                    e.confidence[hits[0]]
                );
            }
        }
    }

    /// A step of 100 grey levels at `angle` through the centre, blurred by
    /// a Gaussian of `blur` px and integrated over each pixel (4x4 samples),
    /// as a lens and a sensor make it.
    fn soft_step(w: usize, h: usize, angle: f32, blur: f32) -> Vec<f32> {
        let (c, s) = (angle.cos(), angle.sin());
        let profile = step_profile(blur);
        let (cx, cy) = (w as f32 / 2.0 + 0.25, h as f32 / 2.0 + 0.25);
        (0..w * h)
            .map(|i| {
                let mut v = 0.0;
                for k in 0..16 {
                    let x = (i % w) as f32 - 0.375 + 0.25 * (k % 4) as f32 - cx;
                    let y = (i / w) as f32 - 0.375 + 0.25 * (k / 4) as f32 - cy;
                    v += 100.0 + 50.0 * profile(x * c + y * s);
                }
                v / 16.0
            })
            .collect()
    }

    #[test]
    fn edge_spread_reads_the_blur_of_the_strongest_edges() {
        let (w, h) = (96, 96);
        for blur in [0.0f32, 0.7, 1.0, 1.5] {
            for deg in [10.0f32, 40.0] {
                let g = soft_step(w, h, deg.to_radians(), blur);
                let e = detect(&g, w, h, &EdgeParams::default());
                assert!(
                    (e.blur_px - blur).abs() < 0.15,
                    "blur {blur} at {deg} deg read as {}",
                    e.blur_px
                );
            }
        }
    }

    #[test]
    fn through_a_soft_lens_a_step_is_still_an_edge() {
        // sigma 1.5 px: a sharp template scores the step about 0.9, under
        // EDISON's high curve (0.96); read through the measured spread it
        // is a whole edge again.
        let (w, h) = (96, 96);
        let g = soft_step(w, h, 25f32.to_radians(), 1.5);
        let e = detect(&g, w, h, &EdgeParams::default());
        let rows_with_edge = (10..86)
            .filter(|&y| (10..86).any(|x| e.is_edge(y * w + x)))
            .count();
        assert!(
            rows_with_edge >= 72,
            "{rows_with_edge} of 76 rows cross an edge"
        );
        let soft = ConfidenceScale::new(&StepTemplates::new(2), 1.5);
        assert!(
            soft.soft < 0.93,
            "a sharp template scores the soft step {}",
            soft.soft
        );
    }

    #[test]
    fn the_confidence_reading_keeps_ramps_and_is_edison_through_a_sharp_lens() {
        let sharp = StepTemplates::new(2);
        let id = ConfidenceScale::new(&sharp, 0.0);
        for rho in [0.2f32, 0.87, 0.95] {
            assert_eq!(id.read(rho), rho);
        }
        let soft = ConfidenceScale::new(&sharp, 1.0);
        // The ramp's own rho is where it was, the soft step's is the sharp
        // step's, and the order of everything between is kept.
        assert!((soft.read(soft.ramp) - soft.ramp).abs() < 1e-6);
        assert!((soft.read(soft.soft) - soft.sharp).abs() < 1e-6);
        assert!(soft.read(0.9) < soft.read(0.91));
        assert!((0.84..0.89).contains(&soft.ramp), "ramp {}", soft.ramp);
        assert!(
            soft.sharp > 0.95 && soft.soft < soft.sharp - 0.03,
            "{soft:?}"
        );
    }

    #[test]
    fn noise_gives_low_confidence_and_no_long_chains() {
        let (w, h) = (128, 128);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let g: Vec<f32> = (0..w * h).map(|_| rng.gen_range(0.0..100.0)).collect();
        let e = detect(&g, w, h, &EdgeParams::default());
        let ridge: Vec<f32> = e.confidence.iter().copied().filter(|&c| c > 0.0).collect();
        let mean = ridge.iter().sum::<f32>() / ridge.len() as f32;
        assert!(mean < 0.6, "mean confidence on noise {mean}");
        let longest = e.chain_length.iter().copied().max().unwrap_or(0);
        assert!(longest < 20, "noise made a chain of {longest} px");
    }

    #[test]
    fn hysteresis_keeps_a_weak_edge_joined_to_a_strong_one_only() {
        // Left half: a strong step (100 levels) fading along its length
        // into a weak one (6 levels); right half: an isolated weak step.
        // The weak steps are real edges (confidence 1) of low rank; only
        // growth from the strong one may keep them.
        let (w, h) = (120, 100);
        let g: Vec<f32> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                if x < 60 {
                    // Smoothstep from 100 (y <= 15) to 6 (y >= 55): no kink.
                    let t = ((y as f32 - 15.0) / 40.0).clamp(0.0, 1.0);
                    let lift = 100.0 - 94.0 * t * t * (3.0 - 2.0 * t);
                    if x >= 30 {
                        lift
                    } else {
                        0.0
                    }
                } else if x >= 90 {
                    6.0
                } else {
                    0.0
                }
            })
            .collect();
        let p = EdgeParams {
            nms: Curve::new(CurveKind::Vertical, 0.1, 0.0),
            high: Curve::new(CurveKind::Box, 0.98, 0.9),
            low: Curve::new(CurveKind::Box, 0.5, 0.8),
            ..EdgeParams::default()
        };
        let e = detect(&g, w, h, &p);
        let column_has_edge =
            |x0: usize, x1: usize, y: usize| (x0..x1).any(|x| e.is_edge(y * w + x));
        assert!(column_has_edge(27, 33, 20), "strong part kept");
        assert!(
            column_has_edge(27, 33, 80),
            "weak part joined to the strong one kept"
        );
        assert!(!column_has_edge(87, 93, 80), "isolated weak edge dropped");
    }

    #[test]
    fn fast_atan2_is_within_a_sixteenth_of_a_bin() {
        for k in 0..3600 {
            let th = k as f32 * std::f32::consts::TAU / 3600.0 - std::f32::consts::PI;
            let (y, x) = (th.sin() * 3.0, th.cos() * 3.0);
            let d = (fast_atan2(y, x) - y.atan2(x)).abs();
            let d = d.min((d - std::f32::consts::TAU).abs());
            assert!(d < 0.0015, "atan2({y}, {x}): off by {d}");
        }
    }

    #[test]
    fn chains_are_cut_at_junctions() {
        // A plus sign: four arms of 10 pixels meeting at one junction.
        let (w, h) = (25, 25);
        let edge: Vec<u32> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                ((x == 12 && (2..=22).contains(&y)) || (y == 12 && (2..=22).contains(&x))) as u32
            })
            .collect();
        let (chain, lengths) = split_at_junctions(&edge, w, h);
        assert_eq!(lengths.len(), 4, "{lengths:?}");
        let mut l = lengths.clone();
        l.sort();
        assert_eq!(l, vec![10, 10, 10, 11], "the junction joins one arm");
        assert!(edge.iter().zip(&chain).all(|(e, c)| (*e != 0) == (*c != 0)));
        // A plain line is one chain.
        let line: Vec<u32> = (0..w * h)
            .map(|i| (i / w == 5 && i % w > 2) as u32)
            .collect();
        assert_eq!(split_at_junctions(&line, w, h).1, vec![22]);
    }

    #[test]
    fn decision_curves() {
        let line = Curve::new(CurveKind::Line, 0.5, 0.5);
        assert!(line.passes(0.3, 0.3) && !line.passes(0.2, 0.2));
        let arc = Curve::new(CurveKind::Arc, 0.5, 0.5);
        assert!(arc.passes(0.4, 0.4) && !arc.passes(0.3, 0.3));
        let bx = Curve::new(CurveKind::Box, 0.9, 0.9);
        assert!(bx.passes(0.95, 0.95) && !bx.passes(1.0, 0.5));
        assert!(Curve::new(CurveKind::Vertical, 0.9, 0.0).passes(0.95, 0.0));
        assert!(!Curve::new(CurveKind::Horizontal, 0.0, 0.9).passes(1.0, 0.5));
    }
}
