//! Relief at the scale of a pile's pieces: how far each point of a surface
//! stands off the quadric fitted to its neighbours within `RELIEF_RADIUS_M`.
//!
//! A rock's faces are planes at that scale, a boulder's curve is a quadric,
//! and the floor is a plane, so they show only the ToF camera's noise (and
//! a few ridges); a heap of broken rock is bumps of its pieces' size
//! everywhere. The figure is the median over the surface, so
//! a rock's few ridges and its rim do not count, and it is compared with
//! the same figure on the floor of the same frame (`floor_relief_m`): the
//! camera's noise, whatever camera and range, is the unit. Nothing here
//! depends on the size of the surface.
//! Pure: plain data in, plain data out.

use nalgebra::{SMatrix, SVector, Vector2};
use rayon::prelude::*;

/// Neighbourhood radius: pieces of broken rock are 2-15 cm across; a
/// quadric over 8 cm follows a rock's face or a 20 cm boulder's curve but
/// not the bumps of a heap of pieces.
pub const RELIEF_RADIUS_M: f64 = 0.08;
/// Fewest neighbours (the point included) for a point's own quadric.
const MIN_NEIGHBOURS: usize = 12;
/// Fewest points with a quadric for a relief figure at all.
const MIN_MEASURED: usize = 12;
/// Most points measured on one surface: the median settles long before.
pub const MAX_MEASURED: usize = 600;

/// The points of `points` measured when there are more than
/// `MAX_MEASURED`: those whose floor position hashes lowest. The sample is
/// a property of each point, not of its place in the list, so a region
/// that gains or loses a few rim points keeps the rest of its sample (a
/// stride through the list shifted every point, and moved one rock's
/// relief ratio by 6-20% when two of its 3,500 points went to a neighbour).
fn measured(points: &[FloorPoint]) -> Vec<usize> {
    if points.len() <= MAX_MEASURED {
        return (0..points.len()).collect();
    }
    let key = |(ab, _): &FloorPoint| {
        let mut h = ab.x.to_bits() ^ ab.y.to_bits().rotate_left(32);
        h ^= h >> 33;
        h = h.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
        h ^= h >> 33;
        h = h.wrapping_mul(0xC4CE_B9FE_1A85_EC53);
        h ^ (h >> 33)
    };
    let mut keyed: Vec<(u64, usize)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| (key(p), i))
        .collect();
    keyed.select_nth_unstable(MAX_MEASURED - 1);
    keyed[..MAX_MEASURED].iter().map(|&(_, i)| i).collect()
}

/// Floor points this close to the floor plane are the floor.
pub const FLOOR_BAND_M: f64 = 0.02;

/// A point on the floor's coordinates: position along the floor, height.
pub type FloorPoint = (Vector2<f64>, f64);

/// The median absolute departure (metres) of points from the quadric
/// through their neighbours among `points` (at most `MAX_MEASURED` of
/// them, chosen by `measured`); `None` when too few points have enough
/// neighbours.
pub fn relief_m(points: &[FloorPoint]) -> Option<f64> {
    let grid = Grid::of(points);
    let r2 = RELIEF_RADIUS_M * RELIEF_RADIUS_M;
    // Each point's fit stands alone, and the median does not depend on
    // their order: measured in parallel.
    let mut departures: Vec<f64> = measured(points)
        .into_par_iter()
        .map(|i| &points[i])
        .filter_map(|(ab, h)| {
            let (cx, cy) = grid.cell(ab);
            // Least squares of h over 1, u, v, u^2, uv, v^2 about the point
            // (u, v in units of the radius, for a well-conditioned system):
            // the normal equations need only the moments of u^i v^j up to
            // the fourth degree, and of h u^i v^j up to the second.
            let mut m = Moments::default();
            for y in cy.saturating_sub(1)..=(cy + 1).min(grid.ny - 1) {
                for x in cx.saturating_sub(1)..=(cx + 1).min(grid.nx - 1) {
                    for &(qx, qy, hq) in grid.points_in(x, y) {
                        let (dx, dy) = (qx - ab.x, qy - ab.y);
                        if dx * dx + dy * dy <= r2 {
                            m.add(dx / RELIEF_RADIUS_M, dy / RELIEF_RADIUS_M, hq);
                        }
                    }
                }
            }
            if m.n < MIN_NEIGHBOURS {
                return None;
            }
            let (a, b) = m.normal_equations();
            let c = a.try_inverse()? * b;
            Some((h - c[0]).abs())
        })
        .collect();
    if departures.len() < MIN_MEASURED {
        return None;
    }
    let k = departures.len() / 2;
    let (_, m, _) = departures.select_nth_unstable_by(k, f64::total_cmp);
    Some(*m)
}

/// Points binned in square cells of `RELIEF_RADIUS_M` over their bounding
/// box, each cell's points contiguous (in their order in the list): a
/// point's neighbours within the radius lie in its cell's 3x3 block.
struct Grid {
    x0: f64,
    y0: f64,
    nx: usize,
    ny: usize,
    /// Where each cell's points start in `pts` (one more entry at the end).
    start: Vec<u32>,
    /// Position along the floor and height.
    pts: Vec<(f64, f64, f64)>,
}

impl Grid {
    fn of(points: &[FloorPoint]) -> Grid {
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for (ab, _) in points {
            (x0, y0, x1, y1) = (x0.min(ab.x), y0.min(ab.y), x1.max(ab.x), y1.max(ab.y));
        }
        let span = |lo: f64, hi: f64| {
            if hi >= lo {
                ((hi - lo) / RELIEF_RADIUS_M) as usize + 1
            } else {
                1
            }
        };
        let (nx, ny) = (span(x0, x1), span(y0, y1));
        let mut g = Grid {
            x0,
            y0,
            nx,
            ny,
            start: vec![0; nx * ny + 1],
            pts: vec![(0.0, 0.0, 0.0); points.len()],
        };
        let cells: Vec<usize> = points
            .iter()
            .map(|(ab, _)| {
                let (x, y) = g.cell(ab);
                y * nx + x
            })
            .collect();
        for &c in &cells {
            g.start[c + 1] += 1;
        }
        for c in 0..nx * ny {
            g.start[c + 1] += g.start[c];
        }
        let mut fill = g.start.clone();
        for (&c, (ab, h)) in cells.iter().zip(points) {
            g.pts[fill[c] as usize] = (ab.x, ab.y, *h);
            fill[c] += 1;
        }
        g
    }

    fn cell(&self, p: &Vector2<f64>) -> (usize, usize) {
        let at = |v: f64, lo: f64, n: usize| (((v - lo) / RELIEF_RADIUS_M) as usize).min(n - 1);
        (at(p.x, self.x0, self.nx), at(p.y, self.y0, self.ny))
    }

    fn points_in(&self, x: usize, y: usize) -> &[(f64, f64, f64)] {
        let c = y * self.nx + x;
        &self.pts[self.start[c] as usize..self.start[c + 1] as usize]
    }
}

/// Sums of u^i v^j (i + j <= 4) and of h u^i v^j (i + j <= 2) over a
/// neighbourhood: what the quadric's normal equations are made of.
#[derive(Default)]
struct Moments {
    n: usize,
    /// u^i v^j at `[i][j]`.
    s: [[f64; 5]; 5],
    /// h u^i v^j at `[i][j]`.
    h: [[f64; 3]; 3],
}

impl Moments {
    fn add(&mut self, u: f64, v: f64, h: f64) {
        let up = [1.0, u, u * u, u * u * u, u * u * u * u];
        let vp = [1.0, v, v * v, v * v * v, v * v * v * v];
        for (i, (row, ui)) in self.s.iter_mut().zip(up).enumerate() {
            for (m, vj) in row[..5 - i].iter_mut().zip(vp) {
                *m += ui * vj;
            }
        }
        for (i, (row, ui)) in self.h.iter_mut().zip(up).enumerate() {
            for (m, vj) in row[..3 - i].iter_mut().zip(vp) {
                *m += h * ui * vj;
            }
        }
        self.n += 1;
    }

    /// A c = b for the quadric c0 + c1 u + c2 v + c3 u^2 + c4 uv + c5 v^2.
    fn normal_equations(&self) -> (SMatrix<f64, 6, 6>, SVector<f64, 6>) {
        const POWERS: [(usize, usize); 6] = [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)];
        let a = SMatrix::<f64, 6, 6>::from_fn(|r, c| {
            let ((i, j), (k, l)) = (POWERS[r], POWERS[c]);
            self.s[i + k][j + l]
        });
        let b = SVector::<f64, 6>::from_fn(|r, _| self.h[POWERS[r].0][POWERS[r].1]);
        (a, b)
    }
}

/// Whether a point is in the floor sample: within `FLOOR_BAND_M` of the
/// floor plane, in squares of 0.4 m every 1.2 m along the floor (a ninth
/// of it, spread over the whole view).
fn in_floor_sample((ab, h): &FloorPoint) -> bool {
    const PITCH_M: f64 = 1.2;
    const SQUARE_M: f64 = 0.4;
    h.abs() < FLOOR_BAND_M
        && ab.x.rem_euclid(PITCH_M) < SQUARE_M
        && ab.y.rem_euclid(PITCH_M) < SQUARE_M
}

/// The floor's own relief in one frame: `relief_m` over the floor sample
/// (`in_floor_sample`) of `points`. The sample is picked in parallel (it
/// reads the whole cloud) and keeps the points' order, so the figure does
/// not depend on the threads.
pub fn floor_relief_m(points: impl IntoParallelIterator<Item = FloorPoint>) -> Option<f64> {
    let floor: Vec<FloorPoint> = points.into_par_iter().filter(in_floor_sample).collect();
    relief_m(&floor)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on a 1 cm lattice over a square of side `side_m`, height `f`.
    fn surface(side_m: f64, f: impl Fn(f64, f64) -> f64) -> Vec<FloorPoint> {
        let n = (side_m / 0.01) as i32;
        (0..n)
            .flat_map(|i| (0..n).map(move |j| (i, j)))
            .map(|(i, j)| {
                let (x, y) = (i as f64 * 0.01, j as f64 * 0.01);
                (Vector2::new(x, y), f(x, y))
            })
            .collect()
    }

    /// Deterministic noise of about `sigma`, uncorrelated between points.
    fn noise(x: f64, y: f64, sigma: f64) -> f64 {
        let s = ((x * 12.9898 + y * 78.233) * 43758.5453).sin() * 43758.5453;
        (s.rem_euclid(1.0) - 0.5) * sigma * 3.46
    }

    #[test]
    fn a_tilted_face_shows_only_its_noise_and_a_heap_of_pieces_its_bumps() {
        let face = surface(0.3, |x, y| 0.2 + 0.4 * x - 0.2 * y + noise(x, y, 0.003));
        // The top of a 20 cm boulder.
        let boulder = surface(0.14, |x, y| {
            let d2 = (x - 0.07).powi(2) + (y - 0.07).powi(2);
            (0.01 - d2).max(0.0).sqrt() + noise(x, y, 0.003)
        });
        let floor = surface(0.6, |x, y| noise(x, y, 0.003));
        // 5 cm pieces standing half their size out of the fines: domes
        // 2.5 cm high on a 5 cm lattice.
        let heap = surface(0.3, |x, y| {
            let (u, v) = ((x / 0.05).fract() - 0.5, (y / 0.05).fract() - 0.5);
            0.1 + 0.025 * (1.0 - 4.0 * (u * u + v * v)).max(0.0) + noise(x, y, 0.003)
        });
        let f = floor_relief_m(floor).unwrap();
        let r = relief_m(&face).unwrap();
        let b = relief_m(&boulder).unwrap();
        let h = relief_m(&heap).unwrap();
        assert!(r < 1.3 * f, "face {r} against floor {f}");
        assert!(b < 1.5 * f, "boulder {b} against floor {f}");
        assert!(h > 2.0 * f, "heap {h} against floor {f}");
    }

    #[test]
    fn too_few_points_give_no_figure() {
        assert_eq!(relief_m(&surface(0.03, |_, _| 0.0)), None);
        // A spread of points too sparse for any quadric.
        let sparse: Vec<FloorPoint> = (0..40)
            .map(|i| (Vector2::new(i as f64 * 0.2, 0.0), 0.0))
            .collect();
        assert_eq!(relief_m(&sparse), None);
    }
}
