//! RGB segmentation: turns an image into regions (a label per pixel).
//!
//! The method's segmenter is `segment_merged`: mean-shift (`mean_shift`,
//! exact or fast, whose seeding is `fast`'s) and, beside it, the embedded
//! confidence edges, then the merging of regions whose boundary the edges
//! do not support. `whole_frame` is the height-only alternative: the frame
//! as one region, which `classify` splits by height above the floor.
//! This module never touches the ToF cloud, the network or the disk.

pub mod blocks;
pub mod edges;
pub mod fast;
pub mod half;
pub mod luv;
pub mod meanshift;
pub mod merge;
pub mod noise;
pub mod regions;

use image::RgbImage;

pub use fast::{fast_factor, fast_modes, fast_modes_of};

/// Regions of one RGB image: `labels[y * width + x]` in `1..=regions`.
#[derive(Clone, Debug, PartialEq)]
pub struct Segmentation {
    pub width: u32,
    pub height: u32,
    pub labels: Vec<u32>,
    pub regions: u32,
    /// Which segmenter produced it (for logs and results).
    pub method: &'static str,
    /// The edges and the length parameter L, when the edge stage ran: the
    /// classifier measures edge_short_ratio on its own regions.
    pub edges: Option<EdgeEvidence>,
    /// Labels come in `block` x `block` squares of one label (2 in fast
    /// mode, whose labels are replicated from the half-size image; 1
    /// otherwise): a consumer may read every `block`-th pixel.
    pub block: u32,
}

/// What the edge stage hands on.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeEvidence {
    pub map: edges::EdgeMap,
    /// Chains shorter than this (full-resolution pixels) are short.
    pub length: u32,
}

impl Segmentation {
    pub fn label(&self, x: u32, y: u32) -> u32 {
        self.labels[(y * self.width + x) as usize]
    }
}

/// The stand-in segmenter: the whole frame as region 1.
pub fn whole_frame(image: &RgbImage) -> Segmentation {
    let (width, height) = image.dimensions();
    Segmentation {
        width,
        height,
        labels: vec![1; (width * height) as usize],
        regions: 1,
        method: "whole-frame",
        edges: None,
        block: 1,
    }
}

use luv::Luv;
use meanshift::Bandwidth;
use regions::RegionMap;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Every pixel climbs at full resolution: the yardstick.
    Exact,
    /// Modes found on a block-averaged image, then assigned back to every
    /// pixel by colour (see `fast_modes`).
    Fast,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeanShiftParams {
    /// Spatial bandwidth, pixels of the full-resolution image.
    pub hs: f64,
    /// Range bandwidth, L*u*v* units: the least it is.
    pub hr: f64,
    /// Smallest region, full-resolution pixels.
    pub min_region: u32,
    pub mode: Mode,
    /// The range bandwidth is at least this many times the image's own
    /// L* noise (`noise::half_luminance_noise`, doubled at full resolution
    /// for exact mode): two pixels of one surface then fall in each other's
    /// range window however dim the lamp, instead of each climbing to a
    /// mode of its own. 0: `hr` alone.
    pub hr_per_noise: f64,
}

impl MeanShiftParams {
    /// The range bandwidth used on `image`, and the L* noise it was read
    /// off at the resolution the modes climb (None when not measured).
    pub fn range_bandwidth(&self, image: &RgbImage) -> (f64, Option<f64>) {
        if self.hr_per_noise <= 0.0 {
            return (self.hr, None);
        }
        let half = noise::half_luminance_noise(image) as f64;
        let sigma = match self.mode {
            Mode::Fast => half,
            // The 2x2 mean halves white noise.
            Mode::Exact => 2.0 * half,
        };
        (self.hr.max(self.hr_per_noise * sigma), Some(sigma))
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SegmentError {
    #[error("image is {0}x{1}: nothing to segment")]
    EmptyImage(u32, u32),
    #[error("{name} = {value}: must be {valid}")]
    BadParameter {
        name: &'static str,
        value: f64,
        /// The values it may take, in words.
        valid: &'static str,
    },
}

/// A mean-shift segmentation: regions, their graph and statistics, and the
/// filtered (mode) colour of every pixel.
#[derive(Clone, Debug)]
pub struct Segmented {
    pub segmentation: Segmentation,
    pub map: RegionMap,
    pub filtered: Filtered,
    /// The range bandwidth the modes climbed with (`range_bandwidth`).
    pub hr: f64,
    /// The image's L* noise it followed (None when not measured).
    pub noise: Option<f64>,
}

/// The filtered image: each pixel's mode colour, kept at the resolution the
/// modes were found at (full for exact mode, half for fast mode) so that
/// fast mode never writes a full-size colour buffer nobody reads.
#[derive(Clone, Debug)]
pub struct Filtered {
    /// Width of `luv`, in its own pixels.
    pub width: usize,
    /// Full-resolution pixels per `luv` pixel along each axis (1 or 2).
    pub scale: usize,
    pub luv: Vec<Luv>,
}

impl Filtered {
    /// The mode colour of full-resolution pixel (x, y).
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> Luv {
        self.luv[(y / self.scale) * self.width + x / self.scale]
    }

    /// Back to RGB at full resolution, for people to look at.
    pub fn to_image(&self, width: u32, height: u32) -> RgbImage {
        let mut out = RgbImage::new(width, height);
        for (x, y, p) in out.enumerate_pixels_mut() {
            *p = image::Rgb(luv::luv_to_rgb(self.at(x as usize, y as usize)));
        }
        out
    }
}

/// Mean-shift segmentation of an RGB image (Comaniciu & Meer; EDISON's
/// colour space, fusion and pruning).
pub fn mean_shift(image: &RgbImage, p: &MeanShiftParams) -> Result<Segmented, SegmentError> {
    let (w, h) = image.dimensions();
    if w == 0 || h == 0 {
        return Err(SegmentError::EmptyImage(w, h));
    }
    if !(p.hr_per_noise.is_finite() && p.hr_per_noise >= 0.0) {
        return Err(SegmentError::BadParameter {
            name: "hr_per_noise",
            value: p.hr_per_noise,
            valid: "zero or a positive finite number",
        });
    }
    for (name, value) in [("hs", p.hs), ("hr", p.hr)] {
        if !(value.is_finite() && value > 0.0) {
            return Err(SegmentError::BadParameter {
                name,
                value,
                valid: "a positive finite number",
            });
        }
    }
    let (w, h) = (w as usize, h as usize);
    let t = std::time::Instant::now();
    let (hr, noise) = p.range_bandwidth(image);
    let p = &MeanShiftParams { hr, ..*p };
    tracing::debug!("mean-shift {w}x{h}: L* noise {noise:?}, hr {hr:.2}");
    let (labels, n, filtered, map) = match p.mode {
        Mode::Exact => {
            let luv = luv::image_to_luv(image);
            let bw = Bandwidth {
                hs: p.hs as f32,
                hr: p.hr as f32,
            };
            let filtered = meanshift::filter(&luv, w, h, bw);
            tracing::debug!("mean-shift exact {w}x{h}: filter {:?}", t.elapsed());
            let (labels, n, map) = regions_of_modes(
                &filtered,
                w,
                h,
                p.hr as f32,
                p.min_region,
                regions::Rules::Edison,
            );
            let filtered = Filtered {
                width: w,
                scale: 1,
                luv: filtered,
            };
            (labels, n, filtered, map)
        }
        Mode::Fast => {
            let win = meanshift::Window::new(Bandwidth {
                hs: (p.hs / 2.0) as f32,
                hr: p.hr as f32,
            });
            let (planes, hw, hh) = half::luv_planes(image, &win);
            let modes = fast_modes_of(&planes, hw, hh, &win, fast_factor(p.hs / 2.0));
            drop(planes);
            tracing::debug!("mean-shift fast {w}x{h}: half-size modes {:?}", t.elapsed());
            let (half_labels, n, half_map) = regions_of_modes(
                &modes,
                hw,
                hh,
                p.hr as f32,
                p.min_region.div_ceil(4),
                regions::Rules::Averaged,
            );
            let labels = upsample(&half_labels, hw, w, h, 2);
            let map = if w == 2 * hw && h == 2 * hh {
                half_map.replicated()
            } else {
                // An odd last row or column is replicated once, not twice.
                RegionMap::build(&labels, w, n, |i| modes[(i / w / 2) * hw + (i % w) / 2])
            };
            let filtered = Filtered {
                width: hw,
                scale: 2,
                luv: modes,
            };
            (labels, n, filtered, map)
        }
    };
    tracing::debug!("mean-shift {w}x{h}: {n} regions after {:?}", t.elapsed());

    Ok(Segmented {
        segmentation: Segmentation {
            width: w as u32,
            height: h as u32,
            labels,
            regions: n,
            method: match p.mode {
                Mode::Exact => "mean-shift exact",
                Mode::Fast => "mean-shift fast",
            },
            edges: None,
            block: match p.mode {
                Mode::Fast if w % 2 == 0 && h % 2 == 0 => 2,
                _ => 1,
            },
        },
        map,
        filtered,
        hr,
        noise,
    })
}

/// Parameters of the stage after mean-shift: edges, then edge-supported
/// merging, then the edge-length feature.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MergeParams {
    pub edges: edges::EdgeParams,
    /// A boundary pixel pair is edge-supported with an edge this close.
    pub tolerance: usize,
    /// Merge when p_r <= t_c.
    pub t_c: f64,
    /// Chains shorter than this (pixels) are short (the paper's L, 50).
    pub length: u32,
}

impl Default for MergeParams {
    fn default() -> Self {
        MergeParams {
            edges: edges::EdgeParams::default(),
            tolerance: 2,
            t_c: 0.3,
            length: 50,
        }
    }
}

/// Mean-shift regions after edge-supported merging, with the edges and the
/// edge-length feature of every merged region.
#[derive(Clone, Debug)]
pub struct Merged {
    pub segmented: Segmented,
    /// Regions mean-shift produced before merging.
    pub regions_before: u32,
    /// Per merged region (label - 1).
    pub edge_lengths: Vec<merge::EdgeLengths>,
}

impl Merged {
    /// The edges the merging used (kept once, in the segmentation).
    pub fn edges(&self) -> &edges::EdgeMap {
        &self
            .segmented
            .segmentation
            .edges
            .as_ref()
            .expect("merge_by_edges sets the edges")
            .map
    }
}

/// The paper's segmentation: mean-shift, embedded-confidence edges on the
/// 2x2-averaged grey image, merging of regions whose common boundary
/// lacks edge support, and the edge-length feature of each result.
pub fn segment_merged(
    image: &RgbImage,
    ms: &MeanShiftParams,
    mp: &MergeParams,
) -> Result<Merged, SegmentError> {
    if !(mp.t_c.is_finite() && (0.0..=1.0).contains(&mp.t_c)) {
        return Err(SegmentError::BadParameter {
            name: "t_c",
            value: mp.t_c,
            valid: "between 0 and 1 (a share of the boundary)",
        });
    }
    // Edges need only the image, so they are found while mean-shift runs:
    // each has serial passes (closure and pruning, hysteresis and chains)
    // that leave a core idle when run one after the other.
    let (seg, edges) = rayon::join(|| mean_shift(image, ms), || detect_edges(image, mp));
    Ok(merge_with_edges(seg?, edges, mp))
}

/// The embedded-confidence edges of an image, on its 2x2-averaged grey
/// image: at full resolution the 5x5 window sees mostly blur and sensor
/// noise (median confidence of ridge pixels 0.43 on a simulated frame, 0.79
/// at half size), and it is 4x cheaper.
pub fn detect_edges(image: &RgbImage, mp: &MergeParams) -> edges::EdgeMap {
    let (half, hw, hh) = edges::half_grey(image);
    let mut edges = edges::detect(&half, hw, hh, &mp.edges);
    edges.scale = 2;
    edges
}

/// The stage after mean-shift alone: edges, merging, the edge feature.
pub fn merge_by_edges(image: &RgbImage, seg: Segmented, mp: &MergeParams) -> Merged {
    let t = std::time::Instant::now();
    let edges = detect_edges(image, mp);
    tracing::debug!("edges {:?}", t.elapsed());
    merge_with_edges(seg, edges, mp)
}

/// Merging of mean-shift's regions by the support of `edges` (found on the
/// same image), then the edge feature of every merged region.
pub fn merge_with_edges(mut seg: Segmented, edges: edges::EdgeMap, mp: &MergeParams) -> Merged {
    let t = std::time::Instant::now();
    let (w, h) = (
        seg.segmentation.width as usize,
        seg.segmentation.height as usize,
    );
    let (hw, hh) = (edges.width, edges.height);
    let support = if seg.filtered.scale == 2 && w == 2 * hw && h == 2 * hh {
        // Fast mode's labels are 2x2 blocks: the boundary and its edge
        // support are counted on the half-size grid the edges live on (each
        // count is half the full-size one, so p_r is the same) at a quarter
        // of the cost.
        let full = &seg.segmentation.labels;
        let half_labels = par_rows(hw, hh, |y| {
            full[2 * y * w..][..w].iter().step_by(2).copied()
        });
        let near = merge::near_edges_own(&edges, mp.tolerance.div_ceil(2));
        merge::boundary_support(&half_labels, hw, &near)
    } else {
        let near = merge::near_edges(&edges, mp.tolerance, w, h);
        merge::boundary_support(&seg.segmentation.labels, w, &near)
    };
    let before = seg.segmentation.regions;
    let (n, map) =
        merge::merge_weak_boundaries(&mut seg.segmentation.labels, &seg.map, &support, mp.t_c);
    let t_merge = t.elapsed();
    let edge_lengths = merge::edge_lengths(&seg.segmentation.labels, w, n, &edges, mp.length);
    tracing::debug!(
        "edges: {} px in {} chains; merging {t_merge:?} ({before} -> {n} regions), edge lengths {:?}",
        edges.edge_pixels(),
        edges.chain_length.len(),
        t.elapsed() - t_merge
    );
    seg.segmentation.regions = n;
    seg.segmentation.method = if seg.filtered.scale == 2 {
        "mean-shift fast + edge merging"
    } else {
        "mean-shift exact + edge merging"
    };
    seg.map = map;
    seg.segmentation.edges = Some(EdgeEvidence {
        map: edges,
        length: mp.length,
    });
    Merged {
        segmented: seg,
        regions_before: before,
        edge_lengths,
    }
}

/// Groups a filtered image into regions: fusion of neighbours with equal
/// modes, EDISON's closure within hr, then pruning below `min_region` pixels.
/// Returns the labels, their count and their region map.
fn regions_of_modes(
    filtered: &[Luv],
    w: usize,
    h: usize,
    hr: f32,
    min_region: u32,
    rules: regions::Rules,
) -> (Vec<u32>, u32, RegionMap) {
    let t = std::time::Instant::now();
    let (mut labels, n) = regions::fuse(filtered, w, h);
    let t_fuse = t.elapsed();
    let mut graph = regions::MergeGraph::new(&labels, w, n, filtered, rules);
    graph.closure(hr);
    let t_closure = t.elapsed();
    graph.prune(min_region.max(1) as u64);
    let (kept, map) = graph.finish(&mut labels);
    tracing::debug!(
        "regions {w}x{h}: fusion {t_fuse:?} ({n}), closure {:?}, pruning {:?} ({kept})",
        t_closure - t_fuse,
        t.elapsed() - t_closure
    );
    (labels, kept, map)
}

/// Pixel replication of an image of `block` x `block` squares (`sw` per
/// row) to `w` x `h`: a connected region stays connected, and each boundary
/// moves by less than a block.
pub(crate) fn upsample<T: Copy + Send + Sync>(
    small: &[T],
    sw: usize,
    w: usize,
    h: usize,
    block: usize,
) -> Vec<T> {
    par_rows(w, h, |y| {
        // A block's pixels at a time, not a division per pixel by the
        // runtime block size.
        small[(y / block) * sw..][..sw]
            .iter()
            .flat_map(move |&v| std::iter::repeat_n(v, block))
            .take(w)
    })
}

/// A `w` x `h` image whose row `y` is the `w` values `row(y)` yields, rows
/// made in parallel straight into the image's memory. Filling full-size
/// buffers first, to overwrite them, was a serial pass each: the fast mode
/// took 51 ms with those passes and 47 ms without (2048x1536, median of
/// alternating runs).
pub(crate) fn par_rows<T: Send, I: Iterator<Item = T>>(
    w: usize,
    h: usize,
    row: impl Fn(usize) -> I + Sync,
) -> Vec<T> {
    use rayon::prelude::*;
    let mut out = Vec::with_capacity(w * h);
    out.spare_capacity_mut()[..w * h]
        .par_chunks_mut(w.max(1))
        .enumerate()
        .for_each(|(y, cells)| {
            let mut written = 0;
            for (cell, v) in cells.iter_mut().zip(row(y)) {
                cell.write(v);
                written += 1;
            }
            assert_eq!(written, w, "row {y} has {written} of {w} values");
        });
    // SAFETY: every row wrote all its w cells (else the assert above
    // panicked and this line is never reached), and the rows tile 0..w*h.
    unsafe { out.set_len(w * h) };
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Four flat patches (quadrants) of clearly different colours, with noise.
    fn patches(w: u32, h: u32, noise: i32) -> RgbImage {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let colours = [
            [120u8, 110, 100],
            [60, 58, 55],
            [180, 170, 150],
            [100, 120, 140],
        ];
        RgbImage::from_fn(w, h, |x, y| {
            let q = (x >= w / 2) as usize + 2 * (y >= h / 2) as usize;
            image::Rgb(
                colours[q].map(|c| (c as i32 + rng.gen_range(-noise..=noise)).clamp(0, 255) as u8),
            )
        })
    }

    fn quadrant_partition_exact(seg: &Segmentation) -> bool {
        let (w, h) = (seg.width, seg.height);
        let q = |x: u32, y: u32| (x >= w / 2) as u32 + 2 * (y >= h / 2) as u32;
        let mut map = std::collections::HashMap::new();
        for y in 0..h {
            for x in 0..w {
                let l = seg.label(x, y);
                if *map.entry(l).or_insert(q(x, y)) != q(x, y) {
                    return false;
                }
            }
        }
        map.len() == 4
    }

    #[test]
    fn noisy_flat_patches_segment_into_exactly_those_patches() {
        let img = patches(96, 64, 4);
        for mode in [Mode::Exact, Mode::Fast] {
            let out = mean_shift(
                &img,
                &MeanShiftParams {
                    hs: 7.0,
                    hr: 6.5,
                    min_region: 50,
                    mode,
                    hr_per_noise: 0.0,
                },
            )
            .unwrap();
            assert_eq!(out.segmentation.regions, 4, "{mode:?}");
            assert!(
                quadrant_partition_exact(&out.segmentation),
                "{mode:?}: labels are not the four quadrants"
            );
            assert_eq!(
                out.map.adjacency.len(),
                4,
                "{mode:?}: four quadrants share four edges (4-adjacency: diagonals do not touch)"
            );
        }
    }

    #[test]
    fn upsampling_replicates_blocks_and_odd_edges_once() {
        // 3x2 blocks of 2 to a 5x3 image: the last column and row are cut.
        let small = [1u32, 2, 3, 4, 5, 6];
        let big = upsample(&small, 3, 5, 3, 2);
        assert_eq!(big, vec![1, 1, 2, 2, 3, 1, 1, 2, 2, 3, 4, 4, 5, 5, 6]);
    }

    #[test]
    #[should_panic(expected = "row 1 has 2 of 3 values")]
    fn a_short_row_is_an_error_not_uninitialised_memory() {
        par_rows(3, 2, |y| std::iter::repeat_n(7u8, 3 - y));
    }

    #[test]
    fn bad_inputs_are_refused_by_name() {
        let img = patches(8, 8, 0);
        let p = MeanShiftParams {
            hs: 7.0,
            hr: 6.5,
            min_region: 50,
            mode: Mode::Exact,
            hr_per_noise: 0.0,
        };
        assert_eq!(
            mean_shift(&RgbImage::new(0, 0), &p).unwrap_err(),
            SegmentError::EmptyImage(0, 0)
        );
        let e = mean_shift(&img, &MeanShiftParams { hs: 0.0, ..p }).unwrap_err();
        assert_eq!(e.to_string(), "hs = 0: must be a positive finite number");
        assert!(mean_shift(&img, &MeanShiftParams { hr: f64::NAN, ..p }).is_err());
    }

    #[test]
    fn labels_are_a_partition_with_consistent_graph() {
        let img = patches(64, 48, 20);
        let out = mean_shift(
            &img,
            &MeanShiftParams {
                hs: 5.0,
                hr: 8.0,
                min_region: 30,
                mode: Mode::Exact,
                hr_per_noise: 0.0,
            },
        )
        .unwrap();
        let seg = &out.segmentation;
        assert!(seg.labels.iter().all(|&l| l >= 1 && l <= seg.regions));
        let area: u64 = out.map.stats.iter().map(|s| s.area).sum();
        assert_eq!(area, (seg.width * seg.height) as u64);
        assert!(
            out.map.stats.iter().all(|s| s.area >= 30),
            "pruning left no small region"
        );
        assert!(out
            .map
            .adjacency
            .iter()
            .all(|e| e.a < e.b && e.b <= seg.regions && e.boundary_px > 0));
    }

    /// The half-size L*u*v* image, padded planes and window fast mode climbs
    /// on, for an image.
    fn half_planes(img: &RgbImage) -> (usize, usize, meanshift::Planes, meanshift::Window) {
        let win = meanshift::Window::new(Bandwidth { hs: 3.5, hr: 6.5 });
        let (planes, hw, hh) = half::luv_planes(img, &win);
        (hw, hh, planes, win)
    }

    #[test]
    fn planes_straight_from_the_image_are_those_of_its_colour_image() {
        // Odd sizes: the lone last row and column are blocks of their own.
        for (w, h) in [(64, 48), (37, 23)] {
            let img = RgbImage::from_fn(w, h, |x, y| {
                let n = (x * 7919 + y * 104_729) % 251;
                image::Rgb([n as u8, (3 * n + x) as u8, (255 - n + y) as u8])
            });
            let (hw, hh, planes, win) = half_planes(&img);
            let (half, w2, h2) = luv::half_image_to_luv(&img);
            assert_eq!((hw, hh), (w2, h2));
            let reference = meanshift::Planes::new(&half, hw, hh, &win);
            for y in 0..hh {
                let (a, b) = (planes.row(y, hw), reference.row(y, hw));
                for k in 0..3 {
                    let bits = |r: &[f32]| r.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(a[k]), bits(b[k]), "{w}x{h}, row {y}, channel {k}");
                }
            }
            // The padding too: a climb at the corner sees the same window.
            let mut m = [[0.0f32; 3]; 2];
            meanshift::climb_all(&planes, &[(0, 0)], &win, &mut m[..1]);
            meanshift::climb_all(&reference, &[(0, 0)], &win, &mut m[1..]);
            assert_eq!(m[0].map(f32::to_bits), m[1].map(f32::to_bits));
        }
    }

    #[test]
    fn seeds_that_skip_their_climb_take_the_mode_it_would_reach() {
        let rig = crate::sim::Rig::from_seed(1, 5.0);
        let frame =
            crate::sim::simulate_scene_frame(&rig, &crate::sim::SceneParams::default(), 7, 0)
                .pair
                .rgb;
        let (hw, hh, planes, win) = half_planes(&frame);
        let f = fast_factor(3.5);
        let all = fast::seed_modes(hw, hh, f, &planes, &win, fast::SeedClimbs::All);
        let some = fast::seed_modes(hw, hh, f, &planes, &win, fast::SeedClimbs::Where2x2Disagree);
        let apart = all
            .iter()
            .zip(&some)
            .filter(|(a, b)| (0..3).any(|k| (a[k] - b[k]).abs() >= regions::FUSE_TOLERANCE))
            .count();
        // A seed that climbs anyway ends where it ends alone, bit for bit; one
        // that skips takes a mode fusion would join with its own.
        let same = all.iter().zip(&some).filter(|(a, b)| a == b).count();
        assert!(
            apart * 100 < all.len(),
            "{apart} of {} seeds moved to another mode",
            all.len()
        );
        assert!(
            same < all.len() * 3 / 4,
            "only {} of {} seeds skipped their climb",
            all.len() - same,
            all.len()
        );
    }

    #[test]
    fn a_small_rock_between_the_first_seeds_keeps_its_own_mode() {
        // A flat floor with a 3x3 pale patch (half-size pixels) centred on a
        // seed between the first-climbed ones, which all see only floor.
        let (w, h) = (64usize, 48usize);
        let (floor, rock) = ([60.0f32, 2.0, 10.0], [80.0f32, 1.0, 14.0]);
        let luv: Vec<Luv> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                if (9..=11).contains(&x) && (9..=11).contains(&y) {
                    rock
                } else {
                    floor
                }
            })
            .collect();
        let modes = fast_modes(&luv, w, h, 3.5, 6.5);
        for y in 9..=11 {
            for x in 9..=11 {
                let m = modes[y * w + x];
                assert!(
                    (0..3).all(|k| (m[k] - rock[k]).abs() < 1.0),
                    "pixel ({x}, {y}) took {m:?}, not the rock's {rock:?}"
                );
            }
        }
        assert!((0..3).all(|k| (modes[0][k] - floor[k]).abs() < 1.0));
    }
}
