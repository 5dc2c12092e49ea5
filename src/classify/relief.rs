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
use std::collections::HashMap;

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
    let key = |p: &Vector2<f64>| {
        (
            (p.x / RELIEF_RADIUS_M).floor() as i64,
            (p.y / RELIEF_RADIUS_M).floor() as i64,
        )
    };
    let mut cells: HashMap<(i64, i64), Vec<u32>> = HashMap::new();
    for (i, (ab, _)) in points.iter().enumerate() {
        cells.entry(key(ab)).or_default().push(i as u32);
    }
    let r2 = RELIEF_RADIUS_M * RELIEF_RADIUS_M;
    // Each point's fit stands alone, and the median does not depend on
    // their order: measured in parallel.
    let mut departures: Vec<f64> = measured(points)
        .into_par_iter()
        .map(|i| &points[i])
        .filter_map(|(ab, h)| {
            let (cx, cy) = key(ab);
            // Least squares of h over 1, u, v, u^2, uv, v^2 about the point
            // (u, v in units of the radius, for a well-conditioned system).
            let (mut a, mut b, mut n) =
                (SMatrix::<f64, 6, 6>::zeros(), SVector::<f64, 6>::zeros(), 0);
            for dy in -1..=1 {
                for dx in -1..=1 {
                    for &j in cells.get(&(cx + dx, cy + dy)).into_iter().flatten() {
                        let (q, hq) = &points[j as usize];
                        let d = q - ab;
                        if d.norm_squared() <= r2 {
                            let (u, w) = (d.x / RELIEF_RADIUS_M, d.y / RELIEF_RADIUS_M);
                            let v = [1.0, u, w, u * u, u * w, w * w];
                            // The upper triangle only (the same products
                            // in the same order), mirrored below.
                            for r in 0..6 {
                                for c in r..6 {
                                    a[(r, c)] += v[r] * v[c];
                                }
                                b[r] += v[r] * *hq;
                            }
                            n += 1;
                        }
                    }
                }
            }
            if n < MIN_NEIGHBOURS {
                return None;
            }
            a.fill_lower_triangle_with_upper_triangle();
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
/// (`in_floor_sample`) of `points`.
pub fn floor_relief_m(points: impl IntoIterator<Item = FloorPoint>) -> Option<f64> {
    let floor: Vec<FloorPoint> = points.into_iter().filter(in_floor_sample).collect();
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
