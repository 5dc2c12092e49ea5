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

/// Samples of one window row tested side by side: the window's rows are
/// read in blocks of this many columns, so that the tests and sums are
/// plain arrays the compiler turns into vector instructions.
const LANES: usize = 8;

/// The colour of the padding around the image: so far from any L*u*v*
/// colour that no window takes it in (its square stays finite), so a window
/// near the border needs no bounds test.
const OUTSIDE: f32 = 1.0e6;

/// The kernel's window: the bandwidths, and the block of pixels that holds
/// every window of radius hs whatever its centre.
#[derive(Clone, Debug)]
pub struct Window {
    pub bw: Bandwidth,
    /// ceil(hs): a window centred in pixel (x0, y0)'s unit square reaches
    /// columns x0 - c + 1 ..= x0 + c, and the same rows.
    c: i64,
    /// Blocks of `LANES` columns per row of the window.
    blocks: usize,
    hs2: f32,
    inv_r2: f32,
}

impl Window {
    pub fn new(bw: Bandwidth) -> Window {
        let c = (bw.hs.ceil() as i64).max(1);
        Window {
            bw,
            c,
            blocks: (2 * c as usize).div_ceil(LANES),
            hs2: bw.hs * bw.hs,
            inv_r2: 1.0 / (bw.hr * bw.hr),
        }
    }

    /// Padding each side of the image for `Planes`: the block reaches at
    /// most this far past the border.
    fn pad(&self) -> usize {
        self.blocks * LANES + 1
    }
}

/// The image in three planes (L, u, v) with `OUTSIDE` padding around it.
pub struct Planes {
    pad: usize,
    stride: usize,
    planes: [Vec<f32>; 3],
}

impl Planes {
    pub fn new(luv: &[Luv], w: usize, h: usize, win: &Window) -> Planes {
        assert_eq!(luv.len(), w * h, "a {w}x{h} image has w * h pixels");
        Planes::from_rows(w, h, win, |y, [l, u, v]| {
            for (x, c) in luv[y * w..][..w].iter().enumerate() {
                (l[x], u[x], v[x]) = (c[0], c[1], c[2]);
            }
        })
    }

    /// The planes of a w x h image whose row y `row(y, [l, u, v])` writes
    /// into the three w-sample slices (rows in parallel, one pass: the
    /// fast mode converts its colours straight into them).
    pub fn from_rows(
        w: usize,
        h: usize,
        win: &Window,
        row: impl Fn(usize, [&mut [f32]; 3]) + Sync,
    ) -> Planes {
        let pad = win.pad();
        let stride = w + 2 * pad;
        let n = stride * (h + 2 * pad);
        let mut planes: [Vec<f32>; 3] = std::array::from_fn(|_| Vec::with_capacity(n));
        let [p0, p1, p2] = &mut planes;
        let (r0, r1, r2) = (
            &mut p0.spare_capacity_mut()[..n],
            &mut p1.spare_capacity_mut()[..n],
            &mut p2.spare_capacity_mut()[..n],
        );
        r0.par_chunks_mut(stride)
            .zip(r1.par_chunks_mut(stride))
            .zip(r2.par_chunks_mut(stride))
            .enumerate()
            .for_each(|(y, ((a, b), c))| {
                let init = |cells: &mut [std::mem::MaybeUninit<f32>]| -> &mut [f32] {
                    for cell in cells.iter_mut() {
                        cell.write(OUTSIDE);
                    }
                    // SAFETY: every cell was written just above.
                    unsafe { &mut *(cells as *mut [std::mem::MaybeUninit<f32>] as *mut [f32]) }
                };
                let (a, b, c) = (init(a), init(b), init(c));
                if (pad..pad + h).contains(&y) {
                    let inner = pad..pad + w;
                    row(
                        y - pad,
                        [&mut a[inner.clone()], &mut b[inner.clone()], &mut c[inner]],
                    );
                }
            });
        for p in &mut planes {
            // SAFETY: the rows above tile all n samples and wrote each one
            // (a panic in `row` never reaches this line).
            unsafe { p.set_len(n) };
        }
        Planes {
            pad,
            stride,
            planes,
        }
    }

    /// The w samples of image row y in each plane.
    pub fn row(&self, y: usize, w: usize) -> [&[f32]; 3] {
        let i = (y + self.pad) * self.stride + self.pad;
        self.planes.each_ref().map(|p| &p[i..i + w])
    }

    #[inline]
    pub fn at(&self, x: usize, y: usize) -> Luv {
        let i = (y + self.pad) * self.stride + x + self.pad;
        self.planes.each_ref().map(|p| p[i])
    }
}

/// One mean-shift step from `y`: the mean of the samples inside the spatial
/// disc (dx^2 + dy^2 < hs^2) and the range ball, or `None` when there are
/// none. Offsets are summed relative to `y`, so that coordinates far from
/// the origin lose no precision.
#[inline(always)]
fn mean_in_window(img: &Planes, y: [f32; 5], win: &Window) -> Option<[f32; 5]> {
    let wl = if y[2] > 80.0 { 4.0 } else { 1.0 };
    let (c, pad) = (win.c, img.pad as i64);
    let (col0, row0) = (floor_i(y[0]) - c + 1, floor_i(y[1]) - c + 1);
    let dx0 = col0 as f32 - y[0];
    let [pl, pu, pv] = &img.planes;
    let (mut n, mut sx, mut sy) = ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
    let (mut s0, mut s1, mut s2) = ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
    for r in 0..2 * c {
        let dy = (row0 + r) as f32 - y[1];
        let dy2 = dy * dy;
        // The block is one row taller than the disc: for hs = 3.5, the top
        // or the bottom row always lies outside it.
        if dy2 >= win.hs2 {
            continue;
        }
        let base = ((row0 + r + pad) * img.stride as i64 + col0 + pad) as usize;
        for b in 0..win.blocks {
            let o = base + b * LANES;
            let (l, u, v): (&[f32; LANES], &[f32; LANES], &[f32; LANES]) = (
                pl[o..o + LANES].try_into().unwrap(),
                pu[o..o + LANES].try_into().unwrap(),
                pv[o..o + LANES].try_into().unwrap(),
            );
            for j in 0..LANES {
                let dx = dx0 + (b * LANES + j) as f32;
                let (d0, d1, d2) = (l[j] - y[2], u[j] - y[3], v[j] - y[4]);
                let inside = (dx * dx + dy2 < win.hs2)
                    & ((wl * d0 * d0 + d1 * d1 + d2 * d2) * win.inv_r2 < 1.0);
                let m = inside as u32 as f32;
                n[j] += m;
                sx[j] += m * dx;
                sy[j] += m * dy;
                s0[j] += m * l[j];
                s1[j] += m * u[j];
                s2[j] += m * v[j];
            }
        }
    }
    let total = |a: [f32; LANES]| a.iter().sum::<f32>();
    let n = total(n);
    (n > 0.0).then(|| {
        [
            y[0] + total(sx) / n,
            y[1] + total(sy) / n,
            total(s0) / n,
            total(s1) / n,
            total(s2) / n,
        ]
    })
}

/// floor() without a libm call: baseline x86-64 has no rounding
/// instruction, and floorf/ceilf calls were a tenth of the climbing time.
#[inline]
fn floor_i(v: f32) -> i64 {
    let t = v as i64;
    t - ((t as f32) > v) as i64
}

/// Climbs in flight at once. One climb is a chain of dependent steps (each
/// window is placed by the previous mean); independent climbs side by side
/// let the processor overlap them. Measured on the fast mode's seeds at
/// 2048x1536, one thread: 28 ms with one in flight, 26 ms with four (on two
/// threads, two and eight in flight measured the same as four).
const IN_FLIGHT: usize = 4;

/// A climb under way: its point and the shifts taken so far.
#[derive(Clone, Copy)]
struct Climb {
    out: usize,
    p: [f32; 5],
    shifts: u32,
}

/// The modes of the pixels `at` (x, y): the colour of each pixel's
/// converged joint-domain point, written to `out` in the same order.
///
/// Compiled twice: with AVX2 where the processor has it (a window row's
/// eight lanes then fit one register), and for baseline x86-64. Both do the
/// same operations in the same order, so their results are identical to the
/// bit; so are they whatever the number of climbs in flight.
pub fn climb_all(img: &Planes, at: &[(usize, usize)], win: &Window, out: &mut [Luv]) {
    assert_eq!(at.len(), out.len(), "one mode per start");
    assert!(
        win.pad() <= img.pad,
        "the planes were padded for a smaller window"
    );
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has just been seen to support AVX2.
        return unsafe { climb_all_avx2(img, at, win, out) };
    }
    climb_all_with(img, at, win, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn climb_all_avx2(img: &Planes, at: &[(usize, usize)], win: &Window, out: &mut [Luv]) {
    climb_all_with(img, at, win, out)
}

#[inline(always)]
fn climb_all_with(img: &Planes, at: &[(usize, usize)], win: &Window, out: &mut [Luv]) {
    let scaled = [win.bw.hs, win.bw.hs, win.bw.hr, win.bw.hr, win.bw.hr].map(|b| 1.0 / b);
    let start = |k: usize| {
        let (x, y) = at[k];
        let c = img.at(x, y);
        Climb {
            out: k,
            p: [x as f32, y as f32, c[0], c[1], c[2]],
            shifts: 0,
        }
    };
    let mut next = at.len().min(IN_FLIGHT);
    let mut flight: Vec<Climb> = (0..next).map(start).collect();
    while !flight.is_empty() {
        let mut means = [None; IN_FLIGHT];
        for (m, c) in means.iter_mut().zip(&flight) {
            *m = mean_in_window(img, c.p, win);
        }
        // Backwards, so that a finished climb's slot is filled by one
        // already seen this round.
        for k in (0..flight.len()).rev() {
            let c = &mut flight[k];
            let done = match means[k] {
                None => Some(c.p),
                Some(m) => {
                    let shift: f32 = if c.shifts == 0 {
                        (0..5).map(|i| ((m[i] - c.p[i]) * scaled[i]).powi(2)).sum()
                    } else {
                        (0..5).map(|i| (m[i] - c.p[i]) * (m[i] - c.p[i])).sum()
                    };
                    c.shifts += 1;
                    c.p = m;
                    (shift < EPSILON || c.shifts >= MAX_ITERATIONS).then_some(m)
                }
            };
            if let Some(mode) = done {
                out[c.out] = [mode[2], mode[3], mode[4]];
                if next < at.len() {
                    flight[k] = start(next);
                    next += 1;
                } else {
                    flight.swap_remove(k);
                }
            }
        }
    }
}

/// Filters every pixel (rows in parallel); returns each pixel's mode colour.
pub fn filter(luv: &[Luv], w: usize, h: usize, bw: Bandwidth) -> Vec<Luv> {
    let win = Window::new(bw);
    filter_planes(&Planes::new(luv, w, h, &win), w, h, &win)
}

/// The same on an image already in planes.
pub fn filter_planes(img: &Planes, w: usize, h: usize, win: &Window) -> Vec<Luv> {
    let mut out = vec![[0.0f32; 3]; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        let at: Vec<_> = (0..w).map(|x| (x, y)).collect();
        climb_all(img, &at, win, row);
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

    /// A textured test image: a ramp, a step and pseudo-random noise.
    fn textured(w: usize, h: usize) -> Vec<Luv> {
        (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                let step = if x + 0.5 * y > 20.0 { 25.0 } else { 0.0 };
                [
                    30.0 + step + 0.3 * x + ((i * 7919) % 17) as f32 * 0.5,
                    4.0 + ((i * 104729) % 11) as f32 * 0.4,
                    -2.0 + step * 0.3 + ((i * 31) % 5) as f32 * 0.2,
                ]
            })
            .collect()
    }

    #[test]
    fn climbs_in_flight_end_where_each_climb_alone_ends() {
        let (w, h) = (40, 30);
        let luv = textured(w, h);
        let win = Window::new(Bandwidth { hs: 3.5, hr: 6.5 });
        let img = Planes::new(&luv, w, h, &win);
        // Corners and borders included: the padding must never count.
        let at: Vec<_> = (0..h)
            .step_by(3)
            .flat_map(|y| (0..w).step_by(2).map(move |x| (x, y)))
            .collect();
        let mut together = vec![[0.0f32; 3]; at.len()];
        climb_all(&img, &at, &win, &mut together);
        let mut shifted = 0;
        for (k, &p) in at.iter().enumerate() {
            let mut alone = [[0.0f32; 3]];
            climb_all(&img, &[p], &win, &mut alone);
            assert_eq!(
                together[k].map(f32::to_bits),
                alone[0].map(f32::to_bits),
                "start {p:?}"
            );
            shifted += (alone[0] != luv[p.1 * w + p.0]) as usize;
        }
        assert!(
            shifted > at.len() / 2,
            "only {shifted} of {} climbs moved",
            at.len()
        );
    }

    /// The baseline path (the one a processor without AVX2 runs) against
    /// the brute-force procedure, on every machine: the AVX2 comparison
    /// below only runs where AVX2 is.
    #[test]
    fn baseline_climbs_match_brute_force() {
        let (w, h) = (24, 18);
        let luv = textured(w, h);
        for hs in [2.0, 3.5] {
            let bw = Bandwidth { hs, hr: 6.5 };
            let win = Window::new(bw);
            let img = Planes::new(&luv, w, h, &win);
            let at: Vec<_> = (0..h).flat_map(|y| (0..w).map(move |x| (x, y))).collect();
            let mut base = vec![[0.0f32; 3]; at.len()];
            climb_all_with(&img, &at, &win, &mut base);
            let slow = brute_force(&luv, w, h, bw);
            let mut moved = 0;
            for (k, (a, b)) in base.iter().zip(&slow).enumerate() {
                for c in 0..3 {
                    assert!(
                        (a[c] - b[c]).abs() < 1e-3,
                        "hs {hs}, pixel {k}: {a:?} vs {b:?}"
                    );
                }
                moved += (*a != luv[k]) as usize;
            }
            assert!(moved > at.len() / 2, "hs {hs}: only {moved} modes moved");
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_and_baseline_climbs_agree_to_the_bit() {
        if !std::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 here: only the baseline path runs");
            return;
        }
        let (w, h) = (40, 30);
        let luv = textured(w, h);
        for hs in [2.0, 3.5, 7.0] {
            let win = Window::new(Bandwidth { hs, hr: 6.5 });
            let img = Planes::new(&luv, w, h, &win);
            let at: Vec<_> = (0..h).flat_map(|y| (0..w).map(move |x| (x, y))).collect();
            let (mut base, mut avx) = (vec![[0.0f32; 3]; at.len()], vec![[0.0f32; 3]; at.len()]);
            climb_all_with(&img, &at, &win, &mut base);
            // SAFETY: AVX2 was detected above.
            unsafe { climb_all_avx2(&img, &at, &win, &mut avx) };
            for (k, (a, b)) in base.iter().zip(&avx).enumerate() {
                assert_eq!(
                    a.map(f32::to_bits),
                    b.map(f32::to_bits),
                    "hs {hs}, pixel {k}"
                );
            }
        }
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
        // An integer hs, the fast mode's half-size hs, and a window wider
        // than one block of lanes.
        for hs in [2.0, 3.5, 4.5] {
            let bw = Bandwidth { hs, hr: 6.5 };
            let fast = filter(&luv, w, h, bw);
            let slow = brute_force(&luv, w, h, bw);
            for (a, b) in fast.iter().zip(&slow) {
                for k in 0..3 {
                    assert!((a[k] - b[k]).abs() < 1e-3, "hs {hs}: {a:?} vs {b:?}");
                }
            }
        }
    }
}
