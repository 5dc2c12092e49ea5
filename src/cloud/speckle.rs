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
    // Depths alone, NaN where invalid (a NaN never agrees): a dense array
    // the neighbour tests read without unpacking options.
    let z: Vec<f32> = cloud
        .points
        .par_iter()
        .map(|p| p.map_or(f32::NAN, |p| p.z))
        .collect();
    // Rows in parallel, each writing its own row of the verdict: indexed
    // output, so no pass gathers pieces afterwards.
    let mut isolated = vec![false; w * h];
    isolated.par_chunks_mut(w).enumerate().for_each(|(y, out)| {
        let row = |yy: Option<usize>| yy.map(|yy| &z[yy * w..(yy + 1) * w]);
        let (above, here, below) = (
            row(y.checked_sub(1)),
            &z[y * w..(y + 1) * w],
            row((y + 1 < h).then_some(y + 1)),
        );
        for (x, o) in out.iter_mut().enumerate() {
            let v = here[x];
            if v.is_nan() {
                continue;
            }
            let tol = AGREE_M.max(AGREE_RELATIVE * v);
            let (x0, x1) = (x.saturating_sub(1), (x + 1).min(w - 1));
            let near = |r: &[f32], skip: Option<usize>| {
                (x0..=x1)
                    .filter(|&xx| Some(xx) != skip && (r[xx] - v).abs() <= tol)
                    .count()
            };
            let agree = above.map_or(0, |r| near(r, None))
                + near(here, Some(x))
                + below.map_or(0, |r| near(r, None));
            *o = agree < MIN_AGREEING;
        }
    });
    cloud
        .points
        .par_iter_mut()
        .zip(&isolated)
        .filter(|(_, &iso)| iso)
        .map(|(p, _)| *p = None)
        .count()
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
