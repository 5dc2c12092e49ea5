//! Isolated ToF returns: airborne dust after blasting or tipping returns
//! single pixels from close to the camera, and such a point, far in front of
//! every neighbour, would stand for a rock metres above the floor. A surface
//! is seen by neighbouring pixels at nearly the same depth; a speck is not.
//! Pure: a cloud in, the same cloud with its specks invalid out.

use crate::frame::TofCloud;
use rayon::prelude::*;

/// Neighbours (of 8) that must see the same surface for a point to stay.
pub const MIN_AGREEING: usize = 2;
/// Depth difference still called the same surface: this much, or
/// `AGREE_RELATIVE` of the depth, whichever is larger (noise and slope grow
/// with range).
pub const AGREE_M: f32 = 0.05;
pub const AGREE_RELATIVE: f32 = 0.02;

/// Invalidates points with fewer than `MIN_AGREEING` valid 8-neighbours
/// within the agreement depth; returns how many were dropped.
pub fn drop_isolated(cloud: &mut TofCloud) -> usize {
    let (w, h) = (cloud.width as usize, cloud.height as usize);
    if w == 0 || h == 0 || cloud.points.len() != w * h {
        return 0;
    }
    // Depths alone, NaN where invalid (a NaN never agrees), framed by a
    // border of NaN: every pixel then has eight neighbours to read.
    let pw = w + 2;
    let mut z = vec![f32::NAN; pw * (h + 2)];
    z.par_chunks_mut(pw)
        .skip(1)
        .zip(cloud.points.par_chunks(w))
        .for_each(|(zr, pr)| {
            for (o, p) in zr[1..=w].iter_mut().zip(pr) {
                *o = p.map_or(f32::NAN, |p| p.z);
            }
        });
    // Rows in parallel, each dropping its own points.
    cloud
        .points
        .par_chunks_mut(w)
        .enumerate()
        .map(|(y, row)| {
            let [above, here, below] = [y, y + 1, y + 2].map(|r| &z[r * pw..(r + 1) * pw]);
            let mut dropped = 0;
            for (x, p) in row.iter_mut().enumerate() {
                let v = here[x + 1];
                if v.is_nan() {
                    continue;
                }
                let tol = AGREE_M.max(AGREE_RELATIVE * v);
                let near = |q: f32| ((q - v).abs() <= tol) as usize;
                let agree = near(above[x])
                    + near(above[x + 1])
                    + near(above[x + 2])
                    + near(here[x])
                    + near(here[x + 2])
                    + near(below[x])
                    + near(below[x + 1])
                    + near(below[x + 2]);
                if agree < MIN_AGREEING {
                    *p = None;
                    dropped += 1;
                }
            }
            dropped
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;

    fn plane(w: u32, h: u32, z: f32) -> TofCloud {
        TofCloud {
            width: w,
            height: h,
            points: (0..w * h)
                .map(|i| Some(Point3::new((i % w) as f32 * 0.01, (i / w) as f32 * 0.01, z)))
                .collect(),
            intensity: vec![0; (w * h) as usize],
        }
    }

    #[test]
    fn a_dust_speck_goes_and_a_surface_with_a_step_stays() {
        let mut c = plane(20, 10, 5.0);
        // A rock: a 4x4 patch 40 cm nearer (a step, not a speck).
        for y in 3..7 {
            for x in 12..16 {
                c.points[y * 20 + x].as_mut().unwrap().z = 4.6;
            }
        }
        // Dust: one pixel 1.5 m from the camera, another in a 2-pixel clump.
        c.points[2 * 20 + 4].as_mut().unwrap().z = 1.5;
        c.points[7 * 20 + 5].as_mut().unwrap().z = 1.2;
        c.points[7 * 20 + 6].as_mut().unwrap().z = 1.21;
        let dropped = drop_isolated(&mut c);
        assert_eq!(dropped, 3, "the speck and the clump of two");
        assert!(c.points[2 * 20 + 4].is_none());
        assert!(c.points[7 * 20 + 5].is_none() && c.points[7 * 20 + 6].is_none());
        // Every rock pixel, corners included, and the floor around it stay.
        assert_eq!(c.points.iter().filter(|p| p.is_some()).count(), 200 - 3);
    }

    #[test]
    fn a_point_among_dropouts_goes() {
        let mut c = plane(5, 5, 5.0);
        for (i, p) in c.points.iter_mut().enumerate() {
            if i != 12 {
                *p = None;
            }
        }
        assert_eq!(drop_isolated(&mut c), 1);
        let mut empty = plane(0, 0, 5.0);
        assert_eq!(drop_isolated(&mut empty), 0);
    }
}
