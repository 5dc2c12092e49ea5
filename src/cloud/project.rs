//! Projects ToF points into the full-resolution RGB image.
//!
//! The two cameras sit a few centimetres apart, so a ToF point can be hidden
//! from the RGB camera behind a nearer surface. A coarse z-buffer keeps, per
//! cell of `zbuffer_px` pixels, only points within `depth_tolerance_m` of the
//! nearest one; the rest are not assigned to any pixel.

use crate::calib::Calibration;
use crate::frame::TofCloud;
use nalgebra::Point3;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProjectedPoint {
    /// The RGB pixel it falls in (its projection rounded; OpenCV's
    /// convention, pixel centres on integers).
    pub pixel: [u32; 2],
    /// The point in the RGB camera frame, metres.
    pub p: Point3<f32>,
}

#[derive(Clone, Debug, Default)]
pub struct ProjectedCloud {
    pub width: u32,
    pub height: u32,
    /// Visible points, in ToF pixel order.
    pub points: Vec<ProjectedPoint>,
    /// Valid ToF points that fell outside the RGB image.
    pub outside: usize,
    /// Points inside the image but hidden behind a nearer surface.
    pub occluded: usize,
}

pub const ZBUFFER_PX: u32 = 4;
pub const DEPTH_TOLERANCE_M: f32 = 0.05;

/// The ToF cloud in the RGB camera's frame, and as the RGB camera sees it.
#[derive(Clone, Debug, Default)]
pub struct RgbView {
    /// Valid ToF points.
    pub valid: usize,
    /// Every `valid / FLOOR_SAMPLE`-th valid ToF point (all of them in a
    /// sparse cloud) in the RGB camera frame, in ToF pixel order, inside the
    /// RGB image or not: what the floor fit works on.
    pub floor_sample: Vec<Point3<f64>>,
    pub projected: ProjectedCloud,
}

/// Points the floor fit sees, about: its least squares are as good on this
/// many as on 300k, and a copy of every point in f64 was a third of the
/// projection's cost.
pub const FLOOR_SAMPLE: usize = 60_000;

/// ToF rows per parallel task: a few dozen tasks a frame.
const ROWS_PER_TASK: usize = 16;

/// Transforms every valid point of a ToF cloud into the RGB frame and
/// projects it through the RGB intrinsics into a `width` x `height` image.
/// One pass over the cloud in parallel (rows of it), each task keeping the
/// nearest range per z-buffer cell over the band of image rows its points
/// fall in; the bands' minima then make the z-buffer (the result does not
/// depend on the order), and the hidden points are dropped, each block of
/// rows alone. (Atomic minima over one shared z-buffer measured a few
/// percent slower.)
pub fn view_from_rgb(cloud: &TofCloud, cal: &Calibration, width: u32, height: u32) -> RgbView {
    use rayon::prelude::*;
    let r = cal.tof_to_rgb.rotation.to_rotation_matrix().into_inner();
    let t = cal.tof_to_rgb.translation.vector;
    let intr = &cal.rgb;
    let gw = width.div_ceil(ZBUFFER_PX) as usize;
    let gh = height.div_ceil(ZBUFFER_PX) as usize;
    let cell = |q: &ProjectedPoint| {
        (q.pixel[1] / ZBUFFER_PX) as usize * gw + (q.pixel[0] / ZBUFFER_PX) as usize
    };
    let task = (cloud.width as usize).max(1) * ROWS_PER_TASK;
    // Valid points before each task's rows: the floor sample takes every
    // `stride`-th valid point of the whole cloud.
    let counts: Vec<usize> = cloud
        .points
        .par_chunks(task)
        .map(|rows| rows.iter().filter(|p| p.is_some()).count())
        .collect();
    let valid: usize = counts.iter().sum();
    let stride = (valid / FLOOR_SAMPLE).max(1);
    let firsts: Vec<usize> = counts
        .iter()
        .scan(0, |before, &n| {
            let first = *before;
            *before += n;
            Some(first)
        })
        .collect();
    let mut blocks: Vec<(Vec<Point3<f64>>, Vec<ProjectedPoint>, Band)> = cloud
        .points
        .par_chunks(task)
        .zip(firsts)
        .map(|(rows, first)| {
            let mut sample = Vec::with_capacity(rows.len() / stride + 1);
            let mut seen = Vec::with_capacity(rows.len());
            // Valid points until the next sampled one: a countdown instead
            // of an integer division per point.
            let mut until_sample = (stride - first % stride) % stride;
            for p in rows.iter().flatten() {
                let q = Point3::from(r * p.cast::<f64>().coords + t);
                if until_sample == 0 {
                    sample.push(q);
                    until_sample = stride;
                }
                until_sample -= 1;
                let Some(px) = intr.project(&q) else {
                    continue;
                };
                // The pixel is `px` rounded; inside the image that is a
                // truncation (a call to `floor` per point cost a tenth here).
                let (u, v) = (px.x + 0.5, px.y + 0.5);
                if u >= 0.0 && v >= 0.0 && u < width as f64 && v < height as f64 {
                    let pp = ProjectedPoint {
                        pixel: [u as u32, v as u32],
                        p: q.cast::<f32>(),
                    };
                    seen.push(pp);
                }
            }
            let band = Band::nearest(&seen, gw);
            (sample, seen, band)
        })
        .collect();
    let inside: usize = blocks.iter().map(|b| b.1.len()).sum();
    // The z-buffer, rows of cells in parallel, each the minimum over the
    // bands that cover it.
    let mut nearest = vec![f32::INFINITY; gw * gh];
    nearest
        .par_chunks_mut(gw)
        .enumerate()
        .for_each(|(row, out)| {
            for (_, _, band) in &blocks {
                if let Some(cells) = band.row(row, gw) {
                    for (o, &v) in out.iter_mut().zip(cells) {
                        *o = o.min(v);
                    }
                }
            }
        });
    blocks.par_iter_mut().for_each(|(_, seen, _)| {
        seen.retain(|q| q.p.coords.norm() <= nearest[cell(q)] + DEPTH_TOLERANCE_M)
    });
    let (sample_blocks, seen_blocks): (Vec<_>, Vec<_>) = blocks
        .into_iter()
        .map(|(sample, seen, _)| (sample, seen))
        .unzip();
    let points = seen_blocks.concat();
    RgbView {
        valid,
        floor_sample: sample_blocks.concat(),
        projected: ProjectedCloud {
            width,
            height,
            occluded: inside - points.len(),
            outside: valid - inside,
            points,
        },
    }
}

/// One task's z-buffer: the nearest range per cell over the rows of cells
/// `first..first + rows` its points fall in.
struct Band {
    first: usize,
    rows: usize,
    nearest: Vec<f32>,
}

impl Band {
    fn nearest(seen: &[ProjectedPoint], gw: usize) -> Band {
        if seen.is_empty() {
            return Band {
                first: 0,
                rows: 0,
                nearest: Vec::new(),
            };
        }
        let row = |q: &ProjectedPoint| (q.pixel[1] / ZBUFFER_PX) as usize;
        let (first, last) = seen.iter().fold((usize::MAX, 0), |(lo, hi), q| {
            (lo.min(row(q)), hi.max(row(q)))
        });
        let rows = last - first + 1;
        let mut nearest = vec![f32::INFINITY; rows * gw];
        for q in seen {
            let c = (row(q) - first) * gw + (q.pixel[0] / ZBUFFER_PX) as usize;
            nearest[c] = nearest[c].min(q.p.coords.norm());
        }
        Band {
            first,
            rows,
            nearest,
        }
    }

    /// Row `row` of the whole z-buffer, if this band covers it.
    fn row(&self, row: usize, gw: usize) -> Option<&[f32]> {
        (row >= self.first && row < self.first + self.rows)
            .then(|| &self.nearest[(row - self.first) * gw..(row - self.first + 1) * gw])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Rotation3, Vector3};

    /// A rig with the ToF 65 mm below the RGB camera.
    fn rig() -> Calibration {
        let k = Matrix3::new(1000.0, 0.0, 500.0, 0.0, 1000.0, 400.0, 0.0, 0.0, 1.0);
        Calibration::new(
            k,
            [0.0; 5],
            Rotation3::identity(),
            Vector3::new(0.0, 0.065, 0.0),
        )
    }

    fn cloud(width: u32, height: u32, points: Vec<Option<Point3<f32>>>) -> TofCloud {
        TofCloud {
            width,
            height,
            intensity: vec![0; points.len()],
            points,
        }
    }

    /// Projects ToF-frame points (one ToF row of them) through `rig()`.
    fn project_tof(points_tof: &[Point3<f64>]) -> ProjectedCloud {
        let points = points_tof.iter().map(|p| Some(p.cast::<f32>())).collect();
        let view = view_from_rgb(
            &cloud(points_tof.len() as u32, 1, points),
            &rig(),
            1000,
            800,
        );
        assert_eq!(view.valid, points_tof.len());
        assert_eq!(
            view.floor_sample.len(),
            points_tof.len(),
            "a sparse cloud, all of it"
        );
        view.projected
    }

    #[test]
    fn point_lands_on_expected_pixel() {
        // X_rgb = X_tof + (0, 0.065, 0): (0.2, -0.065, 4) -> (0.2, 0, 4) -> (550, 400).
        let pc = project_tof(&[Point3::new(0.2, -0.065, 4.0)]);
        assert_eq!(pc.points.len(), 1);
        assert_eq!(pc.points[0].pixel, [550, 400]);
    }

    #[test]
    fn hidden_point_is_not_assigned() {
        // Two points on the same RGB ray, 1 m apart: only the nearer is kept.
        let near = Point3::new(0.1, -0.065, 3.0);
        let far = Point3::new(0.1 * 4.0 / 3.0, -0.065, 4.0);
        let pc = project_tof(&[far, near]);
        assert_eq!(pc.points.len(), 1);
        assert_eq!(pc.occluded, 1);
        assert!((pc.points[0].p.z - 3.0).abs() < 1e-6);
    }

    #[test]
    fn a_point_hidden_by_one_in_another_block_of_rows_is_not_assigned() {
        // The far point in ToF row 0, the near one on the same RGB ray in
        // row 40: different parallel tasks, one z-buffer.
        let (w, h) = (8u32, 48u32);
        let mut points = vec![None; (w * h) as usize];
        points[3] = Some(Point3::new(0.1 * 4.0 / 3.0, -0.065, 4.0));
        points[(40 * w + 5) as usize] = Some(Point3::new(0.1, -0.065, 3.0));
        let view = view_from_rgb(&cloud(w, h, points), &rig(), 1000, 800);
        assert_eq!(view.valid, 2);
        assert_eq!(view.projected.points.len(), 1);
        assert_eq!(view.projected.occluded, 1);
        assert!((view.projected.points[0].p.z - 3.0).abs() < 1e-6);
    }

    #[test]
    fn the_floor_sample_is_an_even_sample_of_a_full_cloud() {
        // A Helios2-sized floor 4 m below, a few pixels without depth.
        let (w, h) = (640u32, 480u32);
        let points: Vec<Option<Point3<f32>>> = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                (i % 97 != 0).then(|| Point3::new((x - 320.0) / 160.0, (y - 240.0) / 160.0, 4.0))
            })
            .collect();
        let valid = points.iter().filter(|p| p.is_some()).count();
        let view = view_from_rgb(&cloud(w, h, points), &rig(), 1000, 800);
        assert_eq!(view.valid, valid);
        let stride = valid / FLOOR_SAMPLE;
        assert!(stride >= 2, "the test needs a cloud to sample");
        assert_eq!(view.floor_sample.len(), valid.div_ceil(stride));
        // Even: every band of rows of the cloud is in it.
        for band in 0..8 {
            let (y0, y1) = (-1.5 + band as f64 * 0.375, -1.5 + (band + 1) as f64 * 0.375);
            let n = view
                .floor_sample
                .iter()
                .filter(|p| p.y - 0.065 >= y0 && p.y - 0.065 < y1)
                .count();
            assert!(
                n.abs_diff(view.floor_sample.len() / 8) < 100,
                "band {band}: {n}"
            );
        }
        let pc = &view.projected;
        assert_eq!(pc.points.len() + pc.outside + pc.occluded, valid);
    }

    #[test]
    fn calibration_mapping_nothing_gives_empty_cloud() {
        let pc = project_tof(&[Point3::new(0.0, 0.0, -4.0)]);
        assert!(pc.points.is_empty());
        assert_eq!(pc.outside, 1);
    }
}
