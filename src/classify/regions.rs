//! Rocks from image regions (the paper's way), made whole by the height map.
//!
//! 1. Units. Each segmentation region gathers the cloud points that project
//!    into it. A region is a unit of its own (whole) when most of its points
//!    stand off the floor (3 cm) and its `height_percentile` height clears
//!    `height_threshold_m`. Inside a region that is mostly floor (mean-shift
//!    joined a faint rock to it), 4-connected patches of `CELL_PX` cells whose
//!    points are mostly above the threshold are units.
//! 2. Flanks. Every unit grows, highest cell first, into the cells of
//!    floor-ish regions while their median height is above
//!    `flank_min_height_m`: a rock's flanks are below the threshold, and
//!    where the colour outline gave them to the floor only the height says
//!    they are rock. At 3 cm instead of 2 the lost rim cost a low rock
//!    (18 cm, even light) a tenth of its IoU.
//! 3. Continuity. Along the common boundary of two units, the median heights
//!    of touching cells are compared; the units are one surface when the
//!    median step is under `MAX_STEP_M` and the boundary is no crease (both
//!    sides rising away from it by more than `MIN_CREASE_M`, as where two
//!    rocks touch). One rock split by shading or along a facet ridge shows
//!    neither. Two units are kept apart at a crease, and where the surface
//!    bends up by `MIN_BEND_M` between two smooth units (a rock lying on
//!    another), also when other units would join them by a detour; unless
//!    what would be joined holds the tops of a heap (`PILE_MIN_TOPS`), whose
//!    pieces lie on each other too.
//! 4. Saddles. A group of units is split where its height map holds two tops
//!    apart: a watershed from the top down, where two tops stay two rocks
//!    only when the saddle between them is deeper than `SADDLE_DEPTH_M` and
//!    `SADDLE_SHARE` of the lower top (rocks that touch, or one colour region
//!    over several rocks of one colour); also when it is `TOUCHING_DEPTH_M`
//!    and `TOUCHING_SHARE` deep and each part's relief is clearly a rock's.
//! 5. Hugging pieces. A rock at most `HUG_AREA` the size of a neighbour that
//!    shares `HUG_SHARE` of its outline with it (a rim, a sliver) joins it.
//! 6. Holes. Seen from above a rock encloses no floor: unlabelled pixels it
//!    encloses (floor-coloured crevices between a pile's stones) are its own,
//!    and so is a cell without points that its unit surrounds on three sides.
//! 7. Touching piles. Once classified, piles that share `PILE_JOIN_SHARE`
//!    of the shorter outline are one heap (`join_touching_piles`); a rock is
//!    never joined so.
//! 8. Pile rims. Once a rock is known to be a pile, its label grows on into
//!    unlabelled floor-ish cells while their median height is above
//!    `PILE_RIM_SHARE` of `flank_min_height_m`: a heap ends in one layer of
//!    pieces, lower than any rock's flank.
//!
//! Ore or pile: by the relief rule, the edge rule and the tops rule (the
//! parent module's doc); the edge feature is measured on each rock's own
//! label mask, and the tops on its height map (the watershed of step 4 at
//! a piece's dip, `Saddles::Pieces`), both before step 7.

use super::geometry::Fragment;
use super::{apply_edge_rule, apply_tops_rule, decide, Classified, ClassifyParams, Roughness};
use crate::cloud::{Plane, ProjectedCloud};
use crate::raster::{nearest8, neighbours4};
use crate::result::{RegionResult, RockClass};
use crate::segment::merge::edge_lengths_by;
use crate::segment::{EdgeEvidence, Segmentation};
use crate::union_find::UnionFind;
use nalgebra::Point3;
use rayon::prelude::*;
use std::collections::{BTreeMap, BinaryHeap};

/// Largest median height difference across a boundary for one surface.
pub const MAX_STEP_M: f64 = 0.04;
/// Two rocks touching meet in a crease: going `CREASE_CELLS` cells away from
/// the boundary, both surfaces rise by more than this (median). One rock
/// split along a facet ridge falls away or stays level instead.
pub const MIN_CREASE_M: f64 = 0.015;
const CREASE_CELLS: usize = CREASE_PX / CELL_PX as usize;
const CREASE_PX: usize = 24;
/// Where one rock lies on another, the surface bends up across their
/// boundary: the upper rock's flank rises from it while the lower rock's
/// top falls away, and the two rises (`CREASE_CELLS` away, median) sum to
/// more than this. One rock split by shading or along a facet ridge bends
/// down or not at all (a facet ridge of a top rock on split stacked1: -8.5
/// cm; the rock below it: +2.6 cm). The pieces of a heap bend up between
/// them too; they are kept together by `join_continuous`'s heap test.
pub const MIN_BEND_M: f64 = 0.015;
/// Units of fewer cells than this (a sliver, a pebble) are never kept apart
/// by their bend: about 7x7 cm at 5 m.
const BEND_MIN_CELLS: usize = 15;
/// Where the smaller unit has fewer cells than this (about 13x13 cm at 5
/// m), the bend is read `NEAR_BEND_CELLS` away: `CREASE_CELLS` would reach
/// across a small rock on top to its far side, and off a small rock below
/// onto the floor (measured on split stune: 59 -> 62 of its 103 ore found
/// with it, stacked 65 -> 68 of 95).
const NEAR_BEND_BELOW_CELLS: usize = 50;
const NEAR_BEND_CELLS: usize = 2;
/// Cells of the height map over the RGB image: about 3.5 ToF points each
/// with the Helios2 over a 2048x1536 Triton image (8 px blocked the outline
/// of a rock whose flanks come from the height map: matched-ore IoU 0.905
/// against 0.914 at 6 px on winze-a, and lower on all nine test recordings).
const CELL_PX: u32 = 6;
/// Points lower than this above the floor are not part of a rock's fragment.
const FRAGMENT_MIN_HEIGHT_M: f64 = 0.03;
/// Fewest points for a region's raised/floor vote.
const MIN_REGION_POINTS: usize = 3;

/// Point indices grouped by a key (cell or region), in one allocation:
/// a counting sort, where a `Vec` per cell cost 50k allocations a frame.
struct Buckets {
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Buckets {
    /// Item `i` goes to bucket `keys[i]` (< n); each bucket lists its items
    /// in ascending order.
    fn new(n: usize, keys: &[u32]) -> Buckets {
        Buckets::some(n, keys.len(), |i| Some(keys[i]))
    }

    /// Item `i` of `0..len` goes to bucket `key(i)` (< n), or to none.
    fn some(n: usize, len: usize, key: impl Fn(usize) -> Option<u32>) -> Buckets {
        let mut start = vec![0u32; n + 1];
        for k in (0..len).filter_map(&key) {
            start[k as usize + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut items = vec![0u32; start[n] as usize];
        for i in 0..len {
            if let Some(k) = key(i) {
                items[fill[k as usize] as usize] = i as u32;
                fill[k as usize] += 1;
            }
        }
        Buckets { start, items }
    }

    fn get(&self, k: usize) -> &[u32] {
        &self.items[self.start[k] as usize..self.start[k + 1] as usize]
    }
}

/// Unlabelled pixels inside rock `id`'s box that the rock encloses: not
/// reached from the box's border without crossing the rock (4-connected).
fn enclosed(labels: &[u16], w: usize, id: u16, bbox: [u32; 4]) -> Vec<usize> {
    let [x0, y0, x1, y1] = bbox.map(|v| v as usize);
    if x1 <= x0 + 2 || y1 <= y0 + 2 {
        return Vec::new();
    }
    let (bw, bh) = (x1 - x0, y1 - y0);
    let at = |x: usize, y: usize| labels[(y0 + y) * w + x0 + x];
    let mut outside = vec![false; bw * bh];
    let mut stack: Vec<usize> = Vec::new();
    for y in 0..bh {
        for x in 0..bw {
            if (x == 0 || y == 0 || x == bw - 1 || y == bh - 1) && at(x, y) != id {
                outside[y * bw + x] = true;
                stack.push(y * bw + x);
            }
        }
    }
    while let Some(k) = stack.pop() {
        for j in neighbours4(k, bw, bh) {
            if !outside[j] && at(j % bw, j / bw) != id {
                outside[j] = true;
                stack.push(j);
            }
        }
    }
    (0..bw * bh)
        .filter(|&k| !outside[k] && at(k % bw, k / bw) == 0)
        .map(|k| (y0 + k / bw) * w + x0 + k % bw)
        .collect()
}

/// A rock's pixel statistics: area, bounding box, sums of x and of y.
type Stat = (u64, [u32; 4], u64, u64);

/// The statistics of no pixels (the box inverted, for `add_stat`).
const NO_PIXELS: Stat = (0, [u32::MAX, u32::MAX, 0, 0], 0, 0);

/// The statistics of full-resolution pixels under the run `[a, e)` of row
/// `y` of an image of `b` x `b` blocks.
fn run_stat(a: usize, e: usize, y: usize, b: usize) -> Stat {
    let (a, e, y, b) = (a as u64 * b as u64, e as u64 * b as u64, y as u64, b as u64);
    let (y0, y1) = (y * b, y * b + b);
    (
        (e - a) * b,
        [a as u32, y0 as u32, e as u32, y1 as u32],
        b * ((a + e - 1) * (e - a) / 2),
        (e - a) * ((y0 + y1 - 1) * b / 2),
    )
}

fn add_stat(t: &mut Stat, s: &Stat) {
    t.0 += s.0;
    t.1 = [
        t.1[0].min(s.1[0]),
        t.1[1].min(s.1[1]),
        t.1[2].max(s.1[2]),
        t.1[3].max(s.1[3]),
    ];
    t.2 += s.2;
    t.3 += s.3;
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Rocks from the segmentation's regions and the cloud: the six steps of
/// the module doc, each a function below, in order.
pub fn classify_regions(
    seg: &Segmentation,
    edges: &EdgeEvidence,
    cloud: &ProjectedCloud,
    floor: &Plane,
    floor_relief: Option<f64>,
    p: &ClassifyParams,
) -> Classified {
    let grid = Grid::new(seg);
    let pts = index_points(&grid, cloud, floor);
    // The regions' votes and the cells' height map need only the points:
    // the two go side by side (each has serial steps of its own).
    let (regions, cells) = rayon::join(
        || vote_regions(&pts, seg.regions as usize, p),
        || height_map(&grid, &pts, p.height_threshold_m),
    );
    let open: Vec<bool> = cells.label.iter().map(|&l| !regions.whole[l]).collect();
    let mut units = find_units(&grid, &cells, &regions.whole);
    grow_flanks(
        &grid,
        &cells,
        &open,
        &mut units.of_cell,
        p.flank_min_height_m,
    );
    fill_dropouts(&grid, &cells, &open, &mut units.of_cell);
    // Cells whose pixels in floor-ish regions a unit claims.
    let claimed: Vec<bool> = (0..grid.cells())
        .map(|c| units.of_cell[c] != 0 && open[c])
        .collect();
    let unit_pts = unit_points(&regions, &cells, &units, &claimed, &pts);
    let ground = Ground {
        cloud,
        pts: &pts,
        floor,
        floor_relief,
    };
    // Each unit's relief, measured only for the boundaries that ask.
    let mut smooth_units: Vec<Option<bool>> = vec![None; units.count];
    let mut smooth = |u: usize| {
        *smooth_units[u]
            .get_or_insert_with(|| smooth_like_rock(&unit_pts[u], &ground, p.pile_relief_ratio))
    };
    let surfaces = join_continuous(&grid, &cells, &units, &mut smooth);
    let rocks = split_at_tops(&grid, &cells, &units, surfaces, &unit_pts, &ground, p);
    let (mut labels, mut stats) = paint_labels(&grid, &regions.whole, &units, &claimed, &rocks);
    let mut rock_pts = rocks.pts;
    join_hugging(&grid, &mut labels, &mut stats, &mut rock_pts);
    // The fragments are measured while the label image is finished (its
    // holes filled) and its edge feature counted: neither needs the other.
    let (mut results, features) = rayon::join(
        || measure_rocks(&rock_pts, cloud, floor, floor_relief, p),
        || {
            fill_holes(&grid, &mut labels, &mut stats);
            // The edge feature of each rock over its own outline and surface
            // (the floor is region 1 here).
            let (lw, sh) = (grid.lw, grid.sh);
            edge_lengths_by(
                |x, y| labels[(y >> sh) * lw + (x >> sh)] as u32 + 1,
                grid.w,
                grid.h,
                rock_pts.len() as u32 + 1,
                &edges.map,
                edges.length,
            )
        },
    );
    set_pixel_stats(&mut results, &stats);
    // The edge rule joins the relief rule, and the tops rule both.
    for (k, r) in results.iter_mut().enumerate() {
        apply_edge_rule(r, features[k + 1].short_ratio(), edges.length, p);
    }
    results.par_iter_mut().zip(&rock_pts).for_each(|(r, idx)| {
        let tops = tops_of_rock(&grid, &cells, &pts, idx);
        apply_tops_rule(r, tops_if_measured(&grid, tops, r.area_px));
    });
    join_touching_piles(
        &grid,
        &cells,
        &ground,
        &mut labels,
        &mut stats,
        &mut rock_pts,
        &mut results,
        p,
    );
    let piles: Vec<bool> = results.iter().map(|r| r.class == RockClass::Pile).collect();
    if piles.contains(&true) {
        let rim_m = p.flank_min_height_m * PILE_RIM_SHARE;
        grow_pile_rims(&grid, &cells, &open, &piles, rim_m, &mut labels, &mut stats);
        set_pixel_stats(&mut results, &stats);
    }
    Classified {
        regions: results,
        labels: super::RockLabels {
            width: grid.w as u32,
            height: grid.h as u32,
            block: grid.b as u32,
            ids: labels,
        },
    }
}

/// Where the decisions are made: the segmentation's labels read one pixel
/// a block, and cells of `CELL_PX` pixels over the image.
struct Grid<'a> {
    labels: &'a [u32],
    /// The image, in pixels.
    w: usize,
    h: usize,
    /// Side of a label block (2 where fast mode's labels are 2x2 blocks:
    /// every pass over pixels reads one pixel a block, and the rock label
    /// image stays in blocks), its log2, and the image in blocks.
    b: usize,
    sh: u32,
    lw: usize,
    lh: usize,
    /// Cell side in pixels, and the image in cells.
    g: usize,
    cw: usize,
    ch: usize,
}

impl<'a> Grid<'a> {
    fn new(seg: &'a Segmentation) -> Grid<'a> {
        let (w, h) = (seg.width as usize, seg.height as usize);
        // Cells must hold whole blocks.
        let b = if seg.block == 2
            && w.is_multiple_of(2)
            && h.is_multiple_of(2)
            && CELL_PX.is_multiple_of(2)
        {
            2
        } else {
            1
        };
        let g = CELL_PX as usize;
        Grid {
            labels: &seg.labels,
            w,
            h,
            b,
            // Blocks by shifts: a division per pixel read was a tenth of the time.
            sh: b.trailing_zeros(),
            lw: w / b,
            lh: h / b,
            g,
            cw: w.div_ceil(g),
            ch: h.div_ceil(g),
        }
    }

    fn cells(&self) -> usize {
        self.cw * self.ch
    }

    /// The segmentation label of block (x, y): its top-left pixel's.
    fn label_of_block(&self, x: usize, y: usize) -> usize {
        self.labels[((y << self.sh) * self.w) + (x << self.sh)] as usize
    }

    fn label_of_px(&self, x: usize, y: usize) -> usize {
        self.label_of_block(x.min(self.w - 1) >> self.sh, y.min(self.h - 1) >> self.sh)
    }
}

/// Per cloud point: its height above the floor, its region and its cell.
struct PointIndex {
    heights: Vec<f64>,
    region_of: Vec<u32>,
    cell: Vec<u32>,
}

/// One parallel pass over chunks of the cloud, written in place (rayon's
/// nested unzip took as long as the work).
fn index_points(grid: &Grid, cloud: &ProjectedCloud, floor: &Plane) -> PointIndex {
    const POINTS_PER_TASK: usize = 8192;
    let np = cloud.points.len();
    let (mut heights, mut region_of, mut cell) = (vec![0.0f64; np], vec![0u32; np], vec![0u32; np]);
    let (g, cw) = (grid.g, grid.cw);
    cloud
        .points
        .par_chunks(POINTS_PER_TASK)
        .zip(heights.par_chunks_mut(POINTS_PER_TASK))
        .zip(region_of.par_chunks_mut(POINTS_PER_TASK))
        .zip(cell.par_chunks_mut(POINTS_PER_TASK))
        .for_each(|(((qs, hs), rs), cs)| {
            for (((q, h), r), c) in qs.iter().zip(hs).zip(rs).zip(cs) {
                let [x, y] = q.pixel.map(|v| v as usize);
                *h = floor.height(&q.p.cast::<f64>());
                *r = grid.label_of_px(x, y) as u32;
                *c = ((y / g) * cw + x / g) as u32;
            }
        });
    PointIndex {
        heights,
        region_of,
        cell,
    }
}

/// The `percentile` top of some points' heights (at least one point).
fn top(heights: &[f64], idx: &[u32], percentile: f64) -> f64 {
    let mut hs: Vec<f64> = idx.iter().map(|&i| heights[i as usize]).collect();
    let k = ((hs.len() - 1) as f64 * percentile / 100.0).round() as usize;
    *hs.select_nth_unstable_by(k, f64::total_cmp).1
}

/// Step 1, per region: the points of those standing off the floor, and
/// whether each is a unit of its own (`whole`), by region id `0..=n`.
struct RegionVotes {
    members: Buckets,
    whole: Vec<bool>,
}

fn vote_regions(pts: &PointIndex, n: usize, p: &ClassifyParams) -> RegionVotes {
    // Per region: its points, and those standing off the floor.
    let counts: Vec<[u32; 2]> = pts
        .region_of
        .par_iter()
        .zip(&pts.heights)
        .fold(
            || vec![[0u32; 2]; n + 1],
            |mut c, (&l, &v)| {
                c[l as usize][0] += 1;
                c[l as usize][1] += (v > FRAGMENT_MIN_HEIGHT_M) as u32;
                c
            },
        )
        .reduce(
            || vec![[0u32; 2]; n + 1],
            |mut a, b| {
                for (x, y) in a.iter_mut().zip(b) {
                    x[0] += y[0];
                    x[1] += y[1];
                }
                a
            },
        );
    // Regions that stand off the floor: most of their points are above the
    // fragment level. Only their points are gathered (the floor's region
    // holds most of the cloud).
    let standing: Vec<bool> = counts
        .iter()
        .map(|&[all, off]| all as usize >= MIN_REGION_POINTS && 2 * off > all)
        .collect();
    let members = Buckets::some(n + 1, pts.region_of.len(), |i| {
        let l = pts.region_of[i];
        standing[l as usize].then_some(l)
    });
    // A region is a unit of its own when it stands off the floor and its
    // top clears the height threshold: a low rock's flanks are below the
    // threshold, so a majority vote at the threshold would call it floor.
    let whole: Vec<bool> = (0..=n)
        .into_par_iter()
        .map(|l| {
            standing[l]
                && top(&pts.heights, members.get(l), p.height_percentile) > p.height_threshold_m
        })
        .collect();
    RegionVotes { members, whole }
}

/// The height map: per cell, its points, the region at its centre, the
/// median height of its points and whether most of them are above the
/// height threshold.
struct Cells {
    pts: Buckets,
    label: Vec<usize>,
    height: Vec<Option<f64>>,
    up: Vec<bool>,
}

fn height_map(grid: &Grid, pts: &PointIndex, threshold_m: f64) -> Cells {
    let (g, cw) = (grid.g, grid.cw);
    let cell_pts = Buckets::new(grid.cells(), &pts.cell);
    let label: Vec<usize> = (0..grid.cells())
        .into_par_iter()
        .map(|c| grid.label_of_px((c % cw) * g + g / 2, (c / cw) * g + g / 2))
        .collect();
    // A few points a cell, copied to the stack.
    let (mut height, mut up) = (Vec::new(), Vec::new());
    (0..grid.cells())
        .into_par_iter()
        .map(|c| {
            let m = cell_pts.get(c);
            if m.is_empty() {
                return (None, false);
            }
            let mut buf = [0.0f64; 16];
            let mut heap = Vec::new();
            let hs: &mut [f64] = if m.len() <= buf.len() {
                &mut buf[..m.len()]
            } else {
                heap.resize(m.len(), 0.0);
                &mut heap
            };
            for (v, &i) in hs.iter_mut().zip(m) {
                *v = pts.heights[i as usize];
            }
            let ups = hs.iter().filter(|&&v| v > threshold_m).count();
            (Some(median(hs)), 2 * ups > m.len())
        })
        .unzip_into_vecs(&mut height, &mut up);
    Cells {
        pts: cell_pts,
        label,
        height,
        up,
    }
}

/// The unit of each cell (0: none). Ids 1..=n are the whole regions,
/// n+1..`count` the raised-cell patches.
struct Units {
    of_cell: Vec<usize>,
    count: usize,
}

/// Step 1, per cell: a whole region's cells are its unit; elsewhere a
/// 4-connected patch of raised cells of one region is a unit.
fn find_units(grid: &Grid, cells: &Cells, whole: &[bool]) -> Units {
    let (cw, ch) = (grid.cw, grid.ch);
    let mut of_cell = vec![0usize; grid.cells()];
    let mut next = whole.len();
    for c in 0..grid.cells() {
        let l = cells.label[c];
        if whole[l] {
            of_cell[c] = l;
        } else if cells.up[c] && of_cell[c] == 0 {
            let mut stack = vec![c];
            of_cell[c] = next;
            while let Some(k) = stack.pop() {
                for j in neighbours4(k, cw, ch) {
                    if of_cell[j] == 0 && cells.up[j] && cells.label[j] == l {
                        of_cell[j] = next;
                        stack.push(j);
                    }
                }
            }
            next += 1;
        }
    }
    Units {
        of_cell,
        count: next,
    }
}

/// Step 2: every unit grows, highest cell first, into the cells of regions
/// that are mostly floor (`open`) while they stand above `flank_min_m`: a
/// rock's flanks are below the height threshold, and where mean-shift gave
/// them to the floor only the height says they are rock. Growing from the
/// top down (a priority flood) stops two touching rocks at the saddle
/// between them, where the continuity rule then judges them.
fn grow_flanks(grid: &Grid, cells: &Cells, open: &[bool], of_cell: &mut [usize], flank_min_m: f64) {
    let (cw, ch) = (grid.cw, grid.ch);
    let grows_into = |j: usize, of_cell: &[usize]| {
        of_cell[j] == 0 && open[j] && cells.height[j].is_some_and(|v| v > flank_min_m)
    };
    // Heap entries are (height in micrometres, cell) packed in one u64, which
    // orders as the pair does. Only cells with somewhere to grow start in
    // it: a cell can only lose such neighbours, so the others would pop and
    // do nothing (most are inside whole regions).
    let entry = |c: usize| {
        let um = cells.height[c].map_or(0.0, |h| (h.max(0.0) * 1e6).min(u32::MAX as f64));
        ((um as u64) << 32) | c as u64
    };
    let mut heap: BinaryHeap<u64> = (0..grid.cells())
        .filter(|&c| of_cell[c] != 0 && neighbours4(c, cw, ch).any(|j| grows_into(j, of_cell)))
        .map(entry)
        .collect();
    while let Some(e) = heap.pop() {
        let k = (e & u32::MAX as u64) as usize;
        for j in neighbours4(k, cw, ch) {
            if grows_into(j, of_cell) {
                of_cell[j] = of_cell[k];
                heap.push(entry(j));
            }
        }
    }
}

/// Step 6, on cells: a cell no point fell in (a dropout, a deep crevice)
/// surrounded by one unit on three sides is that unit's, not a hole in it.
fn fill_dropouts(grid: &Grid, cells: &Cells, open: &[bool], of_cell: &mut [usize]) {
    let (cw, ch) = (grid.cw, grid.ch);
    let fill: Vec<(usize, usize)> = (0..grid.cells())
        .filter(|&c| of_cell[c] == 0 && cells.height[c].is_none() && open[c])
        .filter_map(|c| {
            let around: Vec<usize> = neighbours4(c, cw, ch).map(|j| of_cell[j]).collect();
            let u = *around.iter().max()?;
            (u != 0 && around.iter().filter(|&&v| v == u).count() >= 3).then_some((c, u))
        })
        .collect();
    for (c, u) in fill {
        of_cell[c] = u;
    }
}

/// What step 3 reads along the boundary of two units, per pair of
/// touching cells: the height step, the smaller rise away from it on the
/// two sides (a crease when positive) and their sum (the bend), that also
/// `NEAR_BEND_CELLS` away.
#[derive(Default)]
struct Meeting {
    steps: Vec<f64>,
    rises: Vec<f64>,
    bends: Vec<f64>,
    near_bends: Vec<f64>,
}

/// The boundaries between units, by unit pair (smaller id first).
fn meetings(grid: &Grid, cells: &Cells, units: &Units) -> BTreeMap<(usize, usize), Meeting> {
    let (cw, ch) = (grid.cw, grid.ch);
    let of_cell = &units.of_cell;
    let mut meets: BTreeMap<(usize, usize), Meeting> = BTreeMap::new();
    for c in 0..grid.cells() {
        let (x, y) = (c % cw, c / cw);
        for (j, d) in [
            ((x + 1 < cw).then(|| c + 1), 1),
            ((y + 1 < ch).then(|| c + cw), cw),
        ] {
            let Some(j) = j else { continue };
            let (a, b) = (of_cell[c], of_cell[j]);
            if a == 0 || b == 0 || a == b {
                continue;
            }
            let (Some(ha), Some(hb)) = (cells.height[c], cells.height[j]) else {
                continue;
            };
            let e = meets.entry((a.min(b), a.max(b))).or_default();
            e.steps.push((ha - hb).abs());
            // How much each side rises going `cells` away from the boundary.
            let rises = |cells_away: usize| {
                let inside = |k: Option<usize>, u: usize| {
                    k.filter(|&k| k < cw * ch && of_cell[k] == u)
                        .and_then(|k| cells.height[k])
                };
                let away = cells_away * d;
                let far_a = inside(c.checked_sub(away), a);
                let far_b = inside(Some(j + away), b);
                far_a.zip(far_b).map(|(fa, fb)| (fa - ha, fb - hb))
            };
            if let Some((ra, rb)) = rises(CREASE_CELLS) {
                e.rises.push(ra.min(rb));
                e.bends.push(ra + rb);
            }
            if let Some((ra, rb)) = rises(NEAR_BEND_CELLS) {
                e.near_bends.push(ra + rb);
            }
        }
    }
    meets
}

/// Step 3: units meeting without a height step and without a crease
/// (medians over their touching cells) are one surface, joined the most
/// convex boundary first; no join brings together two units kept apart
/// (a crease, or a bend up between two units `smooth` says are rocks),
/// except inside what holds the tops of a heap.
fn join_continuous(
    grid: &Grid,
    cells: &Cells,
    units: &Units,
    smooth: &mut dyn FnMut(usize) -> bool,
) -> UnionFind {
    let mut size = vec![0usize; units.count];
    for &u in &units.of_cell {
        size[u] += 1;
    }
    let (mut joins, mut apart) = (Vec::new(), Vec::new());
    for ((a, b), mut m) in meetings(grid, cells, units) {
        let crease = !m.rises.is_empty() && median(&mut m.rises) > MIN_CREASE_M;
        let smaller = size[a].min(size[b]);
        let bends = if smaller < NEAR_BEND_BELOW_CELLS {
            &mut m.near_bends
        } else {
            &mut m.bends
        };
        let bend = if bends.is_empty() {
            f64::INFINITY
        } else {
            median(bends)
        };
        let lies_on = bend.is_finite()
            && bend > MIN_BEND_M
            && smaller >= BEND_MIN_CELLS
            && smooth(a)
            && smooth(b);
        if crease || lies_on {
            apart.push((a as u32, b as u32));
        }
        if median(&mut m.steps) < MAX_STEP_M && !crease {
            joins.push((bend, a as u32, b as u32));
        }
    }
    joins.sort_by(|x, y| x.0.total_cmp(&y.0));
    let apart = binding(grid, cells, units, &joins, &apart);
    let mut surfaces = UnionFind::new(units.count);
    for &(_, a, b) in &joins {
        let (ra, rb) = (surfaces.find(a), surfaces.find(b));
        if ra == rb {
            continue;
        }
        let kept_apart = apart.iter().any(|&(x, y)| {
            let (rx, ry) = (surfaces.find(x), surfaces.find(y));
            (rx == ra && ry == rb) || (rx == rb && ry == ra)
        });
        if !kept_apart {
            surfaces.union(a, b);
        }
    }
    surfaces
}

/// The pairs kept apart that a join could bring together: those in one
/// group of all the joins, unless that group is a heap (its height map has
/// `PILE_MIN_TOPS` separate tops; a rock on a rock shows one, the lower
/// rock's being hidden).
fn binding(
    grid: &Grid,
    cells: &Cells,
    units: &Units,
    joins: &[(f64, u32, u32)],
    apart: &[(u32, u32)],
) -> Vec<(u32, u32)> {
    let mut all = UnionFind::new(units.count);
    for &(_, a, b) in joins {
        all.union(a, b);
    }
    let mut group_cells: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    for &(x, y) in apart {
        let r = all.find(x);
        if r == all.find(y) {
            group_cells.insert(r, Vec::new());
        }
    }
    if !group_cells.is_empty() {
        for (c, &u) in units.of_cell.iter().enumerate() {
            if u != 0 {
                if let Some(cs) = group_cells.get_mut(&all.find(u as u32)) {
                    cs.push(c);
                }
            }
        }
    }
    let size = (grid.cw, grid.ch);
    let rock_roots: Vec<u32> = group_cells
        .into_iter()
        .filter(|(_, cs)| separate_tops(cs, &cells.height, size) < super::PILE_MIN_TOPS)
        .map(|(r, _)| r)
        .collect();
    apart
        .iter()
        .copied()
        .filter(|&(x, y)| {
            let r = all.find(x);
            r == all.find(y) && rock_roots.contains(&r)
        })
        .collect()
}

/// Each unit's points: a whole region's own, or its claimed cells' points
/// outside whole regions.
fn unit_points(
    regions: &RegionVotes,
    cells: &Cells,
    units: &Units,
    claimed: &[bool],
    pts: &PointIndex,
) -> Vec<Vec<u32>> {
    let whole = &regions.whole;
    let mut unit_pts: Vec<Vec<u32>> = vec![Vec::new(); units.count];
    for l in 1..whole.len() {
        if whole[l] {
            unit_pts[l] = regions.members.get(l).to_vec();
        }
    }
    for (c, _) in claimed.iter().enumerate().filter(|(_, &on)| on) {
        unit_pts[units.of_cell[c]].extend(
            cells
                .pts
                .get(c)
                .iter()
                .filter(|&&i| !whole[pts.region_of[i as usize] as usize]),
        );
    }
    unit_pts
}

/// The cloud (with each point's height, region and cell) and the floor it
/// stands on, with the floor's own relief.
struct Ground<'a> {
    cloud: &'a ProjectedCloud,
    pts: &'a PointIndex,
    floor: &'a Plane,
    floor_relief: Option<f64>,
}

/// How many basins `split_at_saddles` found.
fn basin_count(basin: &[u32]) -> u32 {
    basin
        .iter()
        .copied()
        .filter(|&b| b != u32::MAX)
        .max()
        .map_or(0, |m| m + 1)
}

/// Each group's cells and their basins (pure, so the groups go in
/// parallel), in group order; `group_of_unit` says which group a unit is
/// in. A group splits at shallower saddles where `rock_like` says every
/// part is a rock, not a heap.
fn basins_of(
    grid: &Grid,
    cells: &Cells,
    units: &Units,
    groups: &[Vec<usize>],
    group_of_unit: &[usize],
    rock_like: impl Fn(&[usize], &[u32]) -> bool + Sync,
) -> Vec<(Vec<usize>, Vec<u32>)> {
    let size = (grid.cw, grid.ch);
    // Cells by group (the last bucket: cells of no group).
    let cell_group: Vec<u32> = (0..grid.cells())
        .map(|c| match units.of_cell[c] {
            0 => groups.len() as u32,
            u => group_of_unit[u].min(groups.len()) as u32,
        })
        .collect();
    let group_cells = Buckets::new(groups.len() + 1, &cell_group);
    (0..groups.len())
        .into_par_iter()
        .map(|gi| {
            let cells_of: Vec<usize> = group_cells.get(gi).iter().map(|&c| c as usize).collect();
            let (basin, finer) = split_at_saddles(&cells_of, &cells.height, size, Saddles::Any);
            if !finer {
                return (cells_of, basin);
            }
            // Only where a shallower saddle was crossed: the second
            // watershed, and the relief's quadric fits, cost time, and most
            // groups are one rock or one heap.
            let (smooth, _) = split_at_saddles(&cells_of, &cells.height, size, Saddles::Smooth);
            if basin_count(&smooth) > basin_count(&basin) && rock_like(&cells_of, &smooth) {
                (cells_of, smooth)
            } else {
                (cells_of, basin)
            }
        })
        .collect()
}

/// Whether every basin of a group is a rock by its relief: under
/// `pile_ratio` times the floor's, as `decide` would class it. Two rocks
/// that touch are each smooth while their seam makes the pair look
/// rougher; the parts of a heap are not all smooth. A basin's points are
/// those of its cells that stand off the floor; unknown relief is not
/// smooth. (A margin under `pile_ratio` held only while the relief was
/// sampled by list position: measured over all its points, the larger of
/// two touching floor-coloured rocks reads 1.20, the margin's limit 1.19.)
fn each_rock_like(
    cells_of: &[usize],
    basin: &[u32],
    cells: &Cells,
    ground: &Ground,
    pile_ratio: f64,
) -> bool {
    let mut parts: Vec<Vec<u32>> = vec![Vec::new(); basin_count(basin) as usize];
    for (&c, &b) in cells_of.iter().zip(basin) {
        if b != u32::MAX {
            parts[b as usize].extend_from_slice(cells.pts.get(c));
        }
    }
    parts
        .iter()
        .all(|part| smooth_like_rock(part, ground, pile_ratio))
}

/// Whether the points `idx` that stand off the floor are smooth as a
/// rock's (relief under `pile_ratio` times the floor's, as `decide` would
/// class them); unknown relief is not smooth.
fn smooth_like_rock(idx: &[u32], ground: &Ground, pile_ratio: f64) -> bool {
    let pts = ground.pts;
    let part: Vec<Point3<f64>> = idx
        .iter()
        .filter(|&&i| pts.heights[i as usize] > FRAGMENT_MIN_HEIGHT_M)
        .map(|&i| ground.cloud.points[i as usize].p.cast::<f64>())
        .collect();
    Roughness::of(&part, ground.floor, ground.floor_relief)
        .ratio()
        .is_some_and(|r| r < pile_ratio)
}

/// The rocks of step 4, before the hugging pieces join them.
struct Rocks {
    /// Each rock's fragment, as point indices; rock id k + 1.
    pts: Vec<Vec<u32>>,
    /// Per unit: the rock its pixels outside any basin cell go to.
    of_unit: Vec<u16>,
    /// Per cell: the rock its pixels outside whole regions (and, in a split
    /// group, all its pixels) belong to.
    of_cell: Vec<u16>,
    /// Per unit: its group was split at a saddle.
    split: Vec<bool>,
    /// Per unit: its group (`usize::MAX`: none).
    group: Vec<usize>,
}

/// Step 4: each group of one-surface units split where its height map
/// holds two tops apart (`split_at_saddles`); a basin with too few points,
/// or too low, is no rock.
fn split_at_tops(
    grid: &Grid,
    cells: &Cells,
    units: &Units,
    mut surfaces: UnionFind,
    unit_pts: &[Vec<u32>],
    ground: &Ground,
    p: &ClassifyParams,
) -> Rocks {
    let (cw, ch) = (grid.cw, grid.ch);
    let pts = ground.pts;
    let mut groups: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for (u, _) in unit_pts
        .iter()
        .enumerate()
        .skip(1)
        .filter(|(_, p)| !p.is_empty())
    {
        groups
            .entry(surfaces.find(u as u32) as usize)
            .or_default()
            .push(u);
    }
    let mut rocks = Rocks {
        pts: Vec::new(),
        of_unit: vec![0u16; units.count],
        of_cell: vec![0u16; grid.cells()],
        split: vec![false; units.count],
        group: vec![usize::MAX; units.count],
    };
    let groups: Vec<Vec<usize>> = groups.into_values().collect();
    for (gi, us) in groups.iter().enumerate() {
        for &u in us {
            rocks.group[u] = gi;
        }
    }
    let rock_like = |cells_of: &[usize], basin: &[u32]| {
        each_rock_like(cells_of, basin, cells, ground, p.pile_relief_ratio)
    };
    let group_basins = basins_of(grid, cells, units, &groups, &rocks.group, rock_like);
    // The basin of each cell of the group at hand; `u32::MAX` elsewhere.
    let mut basin_at = vec![u32::MAX; grid.cells()];
    for (us, (cells_of, basin)) in groups.into_iter().zip(group_basins) {
        let basins = (basin_count(&basin) as usize).max(1);
        for (&c, &b) in cells_of.iter().zip(&basin) {
            basin_at[c] = b;
        }
        // A point whose cell is another unit's (a cell goes by its centre)
        // takes a neighbouring cell's basin, or the first.
        let basin_of_point = |i: u32, at: &[u32]| {
            let c = pts.cell[i as usize] as usize;
            if at[c] != u32::MAX {
                return at[c];
            }
            nearest8(c, cw, ch)
                .find(|&j| at[j] != u32::MAX)
                .map_or(0, |j| at[j])
        };
        let mut idx_by_basin: Vec<Vec<u32>> = vec![Vec::new(); basins];
        for &u in &us {
            for &i in &unit_pts[u] {
                // The fragment is what stands on the floor: a region's outline
                // may take in a rim of floor, whose points would widen the extent.
                if pts.heights[i as usize] > FRAGMENT_MIN_HEIGHT_M {
                    let b = if basins > 1 {
                        basin_of_point(i, &basin_at)
                    } else {
                        0
                    };
                    idx_by_basin[b as usize].push(i);
                }
            }
        }
        let mut id_of_basin = vec![0u16; basins];
        for (b, idx) in idx_by_basin.into_iter().enumerate() {
            if idx.len() < p.min_points as usize
                || rocks.pts.len() >= u16::MAX as usize
                || top(&pts.heights, &idx, p.height_percentile) < p.height_threshold_m
            {
                continue;
            }
            id_of_basin[b] = (rocks.pts.len() + 1) as u16;
            rocks.pts.push(idx);
        }
        // Pixels of the group's regions outside every basin cell go to the
        // first basin that stands as a rock.
        let first = id_of_basin.iter().copied().find(|&id| id > 0).unwrap_or(0);
        for &u in &us {
            rocks.of_unit[u] = first;
            rocks.split[u] = basins > 1;
        }
        for &c in &cells_of {
            let b = std::mem::replace(&mut basin_at[c], u32::MAX);
            if b == u32::MAX {
                continue;
            }
            rocks.of_cell[c] = if id_of_basin[b as usize] > 0 {
                id_of_basin[b as usize]
            } else {
                first
            };
        }
    }
    rocks
}

/// The rock label image (in blocks) and each rock's pixel statistics,
/// strips of rows in parallel; integer sums, so the result does not depend
/// on scheduling.
fn paint_labels(
    grid: &Grid,
    whole: &[bool],
    units: &Units,
    claimed: &[bool],
    rocks: &Rocks,
) -> (Vec<u16>, Vec<Stat>) {
    const STRIP: usize = 64;
    let (lw, lh, b, g, cw) = (grid.lw, grid.lh, grid.b, grid.g, grid.cw);
    let mut labels = vec![0u16; lw * lh];
    let strips: Vec<Vec<Stat>> = labels
        .par_chunks_mut(STRIP * lw)
        .enumerate()
        .map(|(k, out)| {
            let mut stats = vec![NO_PIXELS; rocks.pts.len()];
            // Runs of one label, row by row: this loop sees every pixel (or
            // block), most of them floor. A whole region's run is one rock; a
            // run in a region holding raised patches is split at cell borders.
            let gb = g / b;
            for (r, row) in out.chunks_mut(lw).enumerate() {
                let y = k * STRIP + r;
                let cy = (y * b / g) * cw;
                let mut x = 0;
                while x < lw {
                    let l = grid.label_of_block(x, y);
                    let mut e = x + 1;
                    while e < lw && grid.label_of_block(e, y) == l {
                        e += 1;
                    }
                    let mut put = |a: usize, e: usize, id: u16| {
                        if id == 0 {
                            return;
                        }
                        row[a..e].fill(id);
                        add_stat(&mut stats[id as usize - 1], &run_stat(a, e, y, b));
                    };
                    if whole[l] && !rocks.split[l] {
                        put(x, e, rocks.of_unit[l]);
                    } else {
                        // Cell by cell along the run.
                        let (mut a, mut c) = (x, cy + x / gb);
                        while a < e {
                            let end = ((c - cy + 1) * gb).min(e);
                            if whole[l] {
                                // A split region: each cell of its group's
                                // rocks; others (a cell goes by its centre)
                                // its first rock.
                                let r = rocks.of_cell[c];
                                let u = units.of_cell[c];
                                let own = r > 0 && u != 0 && rocks.group[u] == rocks.group[l];
                                put(a, end, if own { r } else { rocks.of_unit[l] });
                            } else if claimed[c] {
                                // A claimed cell covers its pixels outside whole regions.
                                put(a, end, rocks.of_cell[c]);
                            }
                            (a, c) = (end, c + 1);
                        }
                    }
                    x = e;
                }
            }
            stats
        })
        .collect();
    let mut stats = vec![NO_PIXELS; rocks.pts.len()];
    for strip in strips {
        for (t, s) in stats.iter_mut().zip(strip) {
            add_stat(t, &s);
        }
    }
    (labels, stats)
}

/// A rock's bounding box in label blocks.
fn in_blocks(grid: &Grid, bbox: [u32; 4]) -> [u32; 4] {
    bbox.map(|v| v / grid.b as u32)
}

/// Step 5: a piece that hugs a larger rock (a shaded rim, a lit knob, a
/// sliver of its flank the segmentation cut off) is part of it; the rocks
/// left are numbered again in order.
fn join_hugging(
    grid: &Grid,
    labels: &mut [u16],
    stats: &mut Vec<Stat>,
    rock_pts: &mut Vec<Vec<u32>>,
) {
    let into = hugging(
        labels,
        grid.lw,
        grid.lh,
        &stats.iter().map(|s| s.0).collect::<Vec<_>>(),
        &stats
            .iter()
            .map(|s| in_blocks(grid, s.1))
            .collect::<Vec<_>>(),
    );
    merge_rocks(&into, labels, stats, rock_pts);
}

/// Joins each rock `k` into rock `into[k]` (a rock that stays, `into[t] ==
/// t`): points, pixel statistics and labels; the rocks left are numbered
/// again in order. Each old rock's new index.
fn merge_rocks(
    into: &[usize],
    labels: &mut [u16],
    stats: &mut Vec<Stat>,
    rock_pts: &mut Vec<Vec<u32>>,
) -> Vec<usize> {
    if into.iter().enumerate().all(|(k, &t)| t == k) {
        return (0..into.len()).collect();
    }
    let mut merged: Vec<Option<(Vec<u32>, Stat)>> = std::mem::take(rock_pts)
        .into_iter()
        .zip(std::mem::take(stats))
        .map(Some)
        .collect();
    for k in 0..merged.len() {
        let t = into[k];
        if t != k {
            let (q, s) = merged[k].take().expect("a rock joins once");
            let target = merged[t].as_mut().expect("join targets stay");
            target.0.extend(q);
            add_stat(&mut target.1, &s);
        }
    }
    let mut new_id = vec![0u16; merged.len() + 1];
    for (k, m) in merged.into_iter().enumerate() {
        if let Some((q, s)) = m {
            new_id[k + 1] = (rock_pts.len() + 1) as u16;
            rock_pts.push(q);
            stats.push(s);
        }
    }
    for k in 0..into.len() {
        new_id[k + 1] = new_id[into[k] + 1];
    }
    labels.par_iter_mut().for_each(|l| *l = new_id[*l as usize]);
    (0..into.len())
        .map(|k| new_id[k + 1] as usize - 1)
        .collect()
}

/// Step 6, on pixels: floor-coloured crevices between a pile's stones
/// belong to the floor's region, and would be holes in the pile: seen from
/// above a rock encloses no floor, so what it encloses is its own.
fn fill_holes(grid: &Grid, labels: &mut [u16], stats: &mut [Stat]) {
    let lw = grid.lw;
    let holes: Vec<Vec<usize>> = stats
        .par_iter()
        .enumerate()
        .map(|(k, s)| enclosed(labels, lw, (k + 1) as u16, in_blocks(grid, s.1)))
        .collect();
    for (k, hole) in holes.into_iter().enumerate() {
        for i in hole {
            labels[i] = (k + 1) as u16;
            let (x, y) = (i % lw, i / lw);
            add_stat(&mut stats[k], &run_stat(x, x + 1, y, grid.b));
        }
    }
}

/// A rock's pixel count, box and centroid, from its label statistics.
fn set_pixel_stats(results: &mut [RegionResult], stats: &[Stat]) {
    for (r, s) in results.iter_mut().zip(stats) {
        let n = s.0.max(1) as f64;
        r.area_px = s.0;
        r.bbox_px = s.1;
        r.centroid_px = [s.2 as f64 / n, s.3 as f64 / n];
    }
}

/// A pile's flanks are followed down to this share of `flank_min_height_m`.
const PILE_RIM_SHARE: f64 = 0.5;

/// Step 7, for piles only: a heap thins out at its rim to one layer of
/// pieces, lower than a rock's flanks ever are, so a pile's label grows on
/// into the unlabelled cells of floor-ish regions (breadth first, from its
/// own cells) while their median height stays above `rim_m`. A rock's
/// flanks stop at `flank_min_height_m` because a floor that high beside a
/// rock would join it; beside a heap already known to be a heap, the
/// pieces at its foot are the heap. A cell's median of its 3-4 ToF points
/// is under half the camera's noise, so 1 cm on a floor of 5 mm RMS is
/// about three of its standard deviations, and a leak must pass that in
/// every cell it crosses.
fn grow_pile_rims(
    grid: &Grid,
    cells: &Cells,
    open: &[bool],
    piles: &[bool],
    rim_m: f64,
    labels: &mut [u16],
    stats: &mut [Stat],
) {
    let (cw, ch, lw, lh, gb) = (grid.cw, grid.ch, grid.lw, grid.lh, grid.g / grid.b);
    let blocks = |c: usize| {
        let (x0, y0) = ((c % cw) * gb, (c / cw) * gb);
        (x0.min(lw)..(x0 + gb).min(lw), y0.min(lh)..(y0 + gb).min(lh))
    };
    let is_pile = |id: u16| id != 0 && piles[id as usize - 1];
    // Each cell's pile (0: none) and whether all its blocks are unlabelled.
    let mut owner = vec![0u16; grid.cells()];
    let mut free = vec![true; grid.cells()];
    for (c, (o, f)) in owner.iter_mut().zip(free.iter_mut()).enumerate() {
        let (xs, ys) = blocks(c);
        for y in ys {
            for &id in &labels[y * lw + xs.start..y * lw + xs.end] {
                *f &= id == 0;
                if *o == 0 && is_pile(id) {
                    *o = id;
                }
            }
        }
    }
    let mut queue: std::collections::VecDeque<usize> =
        (0..grid.cells()).filter(|&c| owner[c] != 0).collect();
    while let Some(k) = queue.pop_front() {
        for j in neighbours4(k, cw, ch) {
            if owner[j] != 0 || !free[j] || !open[j] {
                continue;
            }
            if !cells.height[j].is_some_and(|h| h > rim_m) {
                continue;
            }
            let id = owner[k];
            owner[j] = id;
            let (xs, ys) = blocks(j);
            for y in ys {
                labels[y * lw + xs.start..y * lw + xs.end].fill(id);
                add_stat(
                    &mut stats[id as usize - 1],
                    &run_stat(xs.start, xs.end, y, grid.b),
                );
            }
            queue.push_back(j);
        }
    }
}

/// Each rock's measurements and class by relief, in parallel.
fn measure_rocks(
    rock_pts: &[Vec<u32>],
    cloud: &ProjectedCloud,
    floor: &Plane,
    floor_relief: Option<f64>,
    p: &ClassifyParams,
) -> Vec<RegionResult> {
    rock_pts
        .par_iter()
        .enumerate()
        .map(|(k, idx)| measure_rock(k as u32 + 1, idx, cloud, floor, floor_relief, p))
        .collect()
}

/// One rock of id `id` from its points (`idx`): measured, and ore or pile
/// by its relief.
fn measure_rock(
    id: u32,
    idx: &[u32],
    cloud: &ProjectedCloud,
    floor: &Plane,
    floor_relief: Option<f64>,
    p: &ClassifyParams,
) -> RegionResult {
    let pts: Vec<Point3<f64>> = idx
        .iter()
        .map(|&i| cloud.points[i as usize].p.cast::<f64>())
        .collect();
    let frag = Fragment::measure(&pts, floor, p.height_percentile);
    let rough = Roughness::of(&pts, floor, floor_relief);
    decide(id, &frag, pts.len(), rough, p)
}

/// A pile shares at least this share of the shorter outline with another
/// pile when the two are one heap cut apart (along the lit faces of its
/// stones, or at a saddle the watershed took for two rocks'), not two
/// heaps meeting at a corner.
pub const PILE_JOIN_SHARE: f64 = 0.1;

/// Piles that touch along `PILE_JOIN_SHARE` of the shorter outline are one
/// heap: joined, measured again, and a pile as sure as the surest of them
/// (its edge feature their area-weighted mean). A rock is never joined so:
/// only where both sides are heaps.
#[allow(clippy::too_many_arguments)]
fn join_touching_piles(
    grid: &Grid,
    cells: &Cells,
    ground: &Ground,
    labels: &mut [u16],
    stats: &mut Vec<Stat>,
    rock_pts: &mut Vec<Vec<u32>>,
    results: &mut Vec<RegionResult>,
    p: &ClassifyParams,
) {
    let piles: Vec<bool> = results.iter().map(|r| r.class == RockClass::Pile).collect();
    if piles.iter().filter(|&&x| x).count() < 2 {
        return;
    }
    let bbox: Vec<[u32; 4]> = stats.iter().map(|s| in_blocks(grid, s.1)).collect();
    let (outline, shared) = boundaries(labels, grid.lw, grid.lh, &bbox);
    let mut heaps = UnionFind::new(results.len());
    for (&(a, b), &len) in &shared {
        let (a, b) = (a as usize - 1, b as usize - 1);
        let shorter = outline[a + 1].min(outline[b + 1]);
        if piles[a] && piles[b] && len as f64 >= PILE_JOIN_SHARE * shorter as f64 {
            heaps.union(a as u32, b as u32);
        }
    }
    let into: Vec<usize> = (0..results.len())
        .map(|k| heaps.find(k as u32) as usize)
        .collect();
    if into.iter().enumerate().all(|(k, &t)| t == k) {
        return;
    }
    let old = std::mem::take(results);
    let new_index = merge_rocks(&into, labels, stats, rock_pts);
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); rock_pts.len()];
    for (k, &n) in new_index.iter().enumerate() {
        members[n].push(k);
    }
    *results = members
        .par_iter()
        .enumerate()
        .map(|(n, m)| {
            if let [k] = m[..] {
                return RegionResult {
                    id: n as u32 + 1,
                    ..old[k].clone()
                };
            }
            let idx = &rock_pts[n];
            let mut r = measure_rock(
                n as u32 + 1,
                idx,
                ground.cloud,
                ground.floor,
                ground.floor_relief,
                p,
            );
            r.class = RockClass::Pile;
            let (mut weight, mut sum) = (0.0, 0.0);
            for e in m
                .iter()
                .filter_map(|&k| Some((old[k].edge_short_ratio?, old[k].area_px as f64)))
            {
                weight += e.1;
                sum += e.0 * e.1;
            }
            r.edge_short_ratio = (weight > 0.0).then(|| sum / weight);
            r.confidence = m.iter().map(|&k| old[k].confidence).fold(0.5, f64::max);
            r.tops = tops_if_measured(grid, tops_of_rock(grid, cells, ground.pts, idx), stats[n].0);
            r
        })
        .collect();
    set_pixel_stats(results, stats);
}

/// Two tops of one group of cells are two rocks when the saddle between
/// them lies at least this far below the lower top, and at least
/// `SADDLE_SHARE` of its height: rocks that touch meet well down their
/// flanks, while a rock's facets and a pile's stones dip a few centimetres.
/// At a share of 0.3, a 20 cm rock leaning on a 32 cm one in heavy dust, in
/// one colour region, stayed part of it (saddle 5.1 cm down, a quarter of
/// its height; matched IoU 0.70, centroid 130 mm off). Shares from 0.1 to
/// 0.25 gave the same results on the other 14 test recordings: the 4.5 cm
/// decided there.
pub const SADDLE_DEPTH_M: f64 = 0.045;
pub const SADDLE_SHARE: f64 = 0.2;
/// Where each part is clearly a rock by its relief (no heap of pieces), two
/// tops are two rocks already when the saddle lies this far
/// below the lower top and this share of its height: two convex rocks meet
/// low on the smaller one's flank, while a facet or a knob of one rock dips
/// by much less than a third of its height. A pile's stones keep the rule
/// above (they dip a third of a stone's height between stones).
pub const TOUCHING_DEPTH_M: f64 = 0.02;
pub const TOUCHING_SHARE: f64 = 0.35;

/// How deep a saddle keeps two tops apart.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Saddles {
    /// Any group: `SADDLE_DEPTH_M` and `SADDLE_SHARE`.
    Any,
    /// Parts that are rocks: that, or `TOUCHING_DEPTH_M` and `TOUCHING_SHARE`.
    Smooth,
    /// The tops of one rock's pieces: `PIECE_DIP_M`, tops of
    /// `PIECE_MIN_CELLS` (what `separate_tops` counts; no rock is split so).
    Pieces,
}

impl Saddles {
    /// Whether a dip of `dip` below a top `top` high parts two tops.
    fn apart(self, dip: f64, top: f64) -> bool {
        if self == Saddles::Pieces {
            return dip >= PIECE_DIP_M;
        }
        let any = dip >= SADDLE_DEPTH_M.max(SADDLE_SHARE * top);
        any || (self == Saddles::Smooth && dip >= TOUCHING_DEPTH_M.max(TOUCHING_SHARE * top))
    }

    /// Fewest cells a top holds above its saddle to stand apart.
    fn min_cells(self) -> u32 {
        if self == Saddles::Pieces {
            PIECE_MIN_CELLS
        } else {
            SADDLE_MIN_CELLS
        }
    }
}

/// A rock's tops stand apart at a dip of this much: three times the noise
/// of a cell's median height at 7 m (about 5 mm), and less than the dip
/// between two pieces of a heap (a sixth of their spacing and more).
pub const PIECE_DIP_M: f64 = 0.015;
/// A piece's top holds this many cells above its saddle: about a 5 cm
/// stone at 7 m (cells of 2.8 cm); a single cell is a flying pixel or the
/// noise.
const PIECE_MIN_CELLS: u32 = 3;

/// How many tops of `cells` (a rock's) stand apart by `Saddles::Pieces`.
fn separate_tops(cells: &[usize], height: &[Option<f64>], size: (usize, usize)) -> u32 {
    basin_count(&split_at_saddles(cells, height, size, Saddles::Pieces).0)
}

/// Tops are counted only where the ToF camera measured at least this
/// share of a rock's cells: around the holes of a dark, wet rock (a third
/// of its cells measured) the watershed goes round by the flanks and
/// counts the rims as tops; every heap of the tune split had 0.57 or more.
const TOPS_MIN_COVER: f64 = 0.5;

/// A rock's separate tops and how many cells its points (`idx`) fall in.
fn tops_of_rock(grid: &Grid, cells: &Cells, pts: &PointIndex, idx: &[u32]) -> (u32, usize) {
    // Points in ToF pixel order fall in a cell a few at a time: their runs
    // go before the sort.
    let mut of_rock: Vec<usize> = idx.iter().map(|&i| pts.cell[i as usize] as usize).collect();
    of_rock.dedup();
    of_rock.sort_unstable();
    of_rock.dedup();
    let tops = separate_tops(&of_rock, &cells.height, (grid.cw, grid.ch));
    (tops, of_rock.len())
}

/// The tops, where the cells with points are at least `TOPS_MIN_COVER` of
/// those under the rock's label (`area_px`); else unknown.
fn tops_if_measured(grid: &Grid, (tops, measured): (u32, usize), area_px: u64) -> Option<u32> {
    let under = area_px as f64 / (grid.g * grid.g) as f64;
    (measured as f64 >= TOPS_MIN_COVER * under).then_some(tops)
}

/// A top holding fewer cells than this above its saddle (a knob, a flying
/// pixel) is part of its neighbour, however deep the saddle.
const SADDLE_MIN_CELLS: u32 = SADDLE_MIN_PX / (CELL_PX * CELL_PX);
const SADDLE_MIN_PX: u32 = 768;

/// Watershed of a group of cells by height, tops merged unless they are
/// separate by the saddle rule: the basin (0..k) of each of `cells`, in
/// order; `u32::MAX` for cells without a height. Also whether a merge made
/// was one `Saddles::Smooth` would have refused: without one, that rule's
/// watershed is this one. A top on the group's outline, lower than a cell
/// beside it outside the group, is no top of its own at any depth: there a
/// rock lying on this one hides its true top, and the rim it leaves shows
/// a top at every bump (twelve on a 1 m rock of split stacked1). Plain
/// data in, plain data out.
fn split_at_saddles(
    cells: &[usize],
    height: &[Option<f64>],
    (cw, ch): (usize, usize),
    rule: Saddles,
) -> (Vec<u32>, bool) {
    if cells.is_empty() {
        return (Vec::new(), false);
    }
    // Each cell's place in `cells`, on the grid of the group's bounding box
    // (a hash map here cost a tenth of the classification).
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
    for &c in cells {
        let (x, y) = (c % cw, c / cw);
        (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
    }
    let bw = x1 - x0 + 1;
    let mut slot = vec![u32::MAX; bw * (y1 - y0 + 1)];
    let local = |c: usize| (c / cw - y0) * bw + c % cw - x0;
    for (k, &c) in cells.iter().enumerate() {
        slot[local(c)] = k as u32;
    }
    let in_group = |j: usize| {
        let (x, y) = (j % cw, j / cw);
        let s = if (x0..=x1).contains(&x) && (y0..=y1).contains(&y) {
            slot[local(j)]
        } else {
            u32::MAX
        };
        (s != u32::MAX).then_some(s as usize)
    };
    // Highest first, ties in `cells` order.
    let mut order: Vec<(f64, usize)> = (0..cells.len())
        .filter_map(|k| height[cells[k]].map(|h| (h, k)))
        .collect();
    order.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    // Union-find over cells; a root carries its top's height and size.
    let mut basin = UnionFind::new(cells.len());
    let mut top = vec![0.0f64; cells.len()];
    let mut size = vec![0u32; cells.len()];
    let mut done = vec![false; cells.len()];
    // Per top: it lies on the group's outline below a surface outside it.
    let mut hidden = vec![false; cells.len()];
    let mut finer = false;
    for &(h, k) in &order {
        // The distinct tops around the cell (at most its 8 neighbours'),
        // on the stack rather than in a vector allocated per cell.
        let (mut around, mut count) = ([0usize; 8], 0);
        for j in nearest8(cells[k], cw, ch) {
            if let Some(j) = in_group(j) {
                if done[j] {
                    let r = basin.find(j as u32) as usize;
                    if !around[..count].contains(&r) {
                        around[count] = r;
                        count += 1;
                    }
                }
            }
        }
        let roots = &mut around[..count];
        done[k] = true;
        if roots.is_empty() {
            top[k] = h;
            size[k] = 1;
            hidden[k] = nearest8(cells[k], cw, ch)
                .any(|j| in_group(j).is_none() && height[j].is_some_and(|hj| hj > h));
            continue;
        }
        // The highest top takes the cell; lower tops join it unless the
        // saddle here keeps them apart.
        roots.sort_by(|&a, &b| top[b].total_cmp(&top[a]).then(a.cmp(&b)));
        let main = roots[0];
        for &r in &roots[1..] {
            let dip = top[r] - h;
            let big = size[r] >= rule.min_cells() && size[main] >= rule.min_cells();
            let big = big && !hidden[r];
            let apart = big && rule.apart(dip, top[r]);
            finer |= big && !apart && Saddles::Smooth.apart(dip, top[r]);
            if !apart {
                basin.attach(r as u32, main as u32);
                size[main] += size[r];
            }
        }
        basin.attach(k as u32, main as u32);
        size[main] += 1;
    }
    // Basins numbered by their first cell in `cells` order.
    let mut number = vec![u32::MAX; cells.len()];
    let mut basins = 0;
    let numbered = (0..cells.len())
        .map(|k| {
            if !done[k] {
                return u32::MAX;
            }
            let r = basin.find(k as u32) as usize;
            if number[r] == u32::MAX {
                number[r] = basins;
                basins += 1;
            }
            number[r]
        })
        .collect();
    (numbered, finer)
}

/// A rock at most `HUG_AREA` the size of a neighbour, whose label-image
/// outline lies at least `HUG_SHARE` along it, is part of it: a shaded rim,
/// a lit knob or a sliver of flank the segmentation cut off shares a third
/// to a half of its outline with its rock. Two rocks of a size side by
/// side are never joined by this.
pub const HUG_SHARE: f64 = 0.25;
pub const HUG_AREA: f64 = 0.1;

/// Each rock's outline length in the label image (index = id; 0 is the
/// floor) and the length each pair of rocks shares, in label pixels.
fn boundaries(
    labels: &[u16],
    w: usize,
    h: usize,
    bbox: &[[u32; 4]],
) -> (Vec<u64>, BTreeMap<(u16, u16), u64>) {
    let n = bbox.len();
    // Only columns within a rock's box (one pixel wider) can hold a boundary
    // touching it: per row, the merged column spans of the boxes there.
    let spans = |y: usize| {
        let mut v: Vec<(usize, usize)> = bbox
            .iter()
            .filter(|b| (b[1] as usize) <= y + 1 && y < b[3] as usize)
            .map(|b| ((b[0] as usize).saturating_sub(1), (b[2] as usize).min(w)))
            .collect();
        v.sort_unstable();
        let mut out: Vec<(usize, usize)> = Vec::with_capacity(v.len());
        for (a, b) in v {
            match out.last_mut() {
                Some(l) if a <= l.1 => l.1 = l.1.max(b),
                _ => out.push((a, b)),
            }
        }
        out
    };
    // Outline length per rock, and length shared per pair, in strips.
    (0..h)
        .into_par_iter()
        .fold(
            || (vec![0u64; n + 1], BTreeMap::<(u16, u16), u64>::new()),
            |(mut out, mut sh), y| {
                let row = &labels[y * w..(y + 1) * w];
                let below = (y + 1 < h).then(|| &labels[(y + 1) * w..(y + 2) * w]);
                let mut meet = |a: u16, b: u16| {
                    if a == b {
                        return;
                    }
                    out[a as usize] += 1;
                    out[b as usize] += 1;
                    if a > 0 && b > 0 {
                        *sh.entry((a.min(b), a.max(b))).or_default() += 1;
                    }
                };
                for (a, b) in spans(y) {
                    for x in a..b {
                        if x + 1 < w {
                            meet(row[x], row[x + 1]);
                        }
                        if let Some(b) = below {
                            meet(row[x], b[x]);
                        }
                    }
                }
                (out, sh)
            },
        )
        .reduce(
            || (vec![0u64; n + 1], BTreeMap::new()),
            |(mut a, mut sa), (b, sb)| {
                for (x, y) in a.iter_mut().zip(b) {
                    *x += y;
                }
                for (k, v) in sb {
                    *sa.entry(k).or_default() += v;
                }
                (a, sa)
            },
        )
}

/// For each rock (index = id - 1), the rock it is part of (itself when none):
/// the much larger rock along which at least `HUG_SHARE` of its outline runs,
/// followed to the end so that every index points at a rock that stays.
fn hugging(labels: &[u16], w: usize, h: usize, area: &[u64], bbox: &[[u32; 4]]) -> Vec<usize> {
    let n = area.len();
    let (outline, shared) = boundaries(labels, w, h, bbox);
    let mut into: Vec<usize> = (0..n).collect();
    // Per small rock, the larger neighbour it shares most with.
    let mut best: Vec<(u64, usize)> = vec![(0, usize::MAX); n];
    for (&(a, b), &len) in &shared {
        let (a, b) = (a as usize - 1, b as usize - 1);
        let (small, big) = if (area[a], a) < (area[b], b) {
            (a, b)
        } else {
            (b, a)
        };
        if len > best[small].0 {
            best[small] = (len, big);
        }
    }
    for k in 0..n {
        let (len, big) = best[k];
        if big != usize::MAX
            && len as f64 >= HUG_SHARE * outline[k + 1] as f64
            && area[k] as f64 <= HUG_AREA * area[big] as f64
        {
            into[k] = big;
        }
    }
    // Chains end at a rock that stays: each step goes to a larger rock.
    for k in 0..n {
        let mut t = into[k];
        while into[t] != t {
            t = into[t];
        }
        into[k] = t;
    }
    into
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_hold_each_item_once_in_order() {
        // Keys with empty buckets, a crowded one, and items in no bucket.
        let keys: Vec<u32> = (0..10_000u32).map(|i| (i * 7919 % 13) * (i % 3)).collect();
        let b = Buckets::some(40, keys.len(), |i| (keys[i] != 12).then_some(keys[i]));
        for k in 0..40 {
            let want: Vec<u32> = (0..keys.len() as u32)
                .filter(|&i| keys[i as usize] == k as u32 && k != 12)
                .collect();
            assert_eq!(b.get(k), &want[..], "bucket {k}");
        }
        assert_eq!(b.items.len(), keys.iter().filter(|&&k| k != 12).count());
        let all = Buckets::new(40, &keys);
        assert_eq!(all.items.len(), keys.len());
        assert_eq!(all.get(0).len(), keys.iter().filter(|&&k| k == 0).count());
    }
    use crate::cloud::ProjectedPoint;
    use crate::segment::edges::EdgeMap;
    use nalgebra::{Point3, Vector3};

    const W: u32 = 200;
    const H: u32 = 100;
    const F: f32 = 400.0;

    /// The segmentation's split, on a cell boundary (6 px cells), so that
    /// the step rule sees no cell mixing both sides.
    const SPLIT: f32 = 102.0;

    /// A 200x100 view straight down from 5 m (1 px = 1.25 cm) of the surface
    /// `height(x_px, y_px)`, split by the segmentation at `SPLIT`.
    fn scene(height: impl Fn(f32, f32) -> f32) -> (Segmentation, EdgeEvidence, ProjectedCloud) {
        let split = |u: f32, _| 1 + (u >= SPLIT) as u32;
        scene_of(W, H, (split, 2), height)
    }

    /// A `w` x `h` view straight down from 5 m (1 px = 1.25 cm) of the
    /// surface `height(x_px, y_px)`, segmented into `regions` by `label`.
    fn scene_of(
        w: u32,
        h: u32,
        (label, regions): (impl Fn(f32, f32) -> u32, u32),
        height: impl Fn(f32, f32) -> f32,
    ) -> (Segmentation, EdgeEvidence, ProjectedCloud) {
        let at = |i: u32| ((i % w) as f32, (i / w) as f32);
        let labels = (0..w * h)
            .map(|i| {
                let (u, v) = at(i);
                label(u, v)
            })
            .collect();
        let seg = Segmentation {
            width: w,
            height: h,
            labels,
            regions,
            method: "test",
            edges: None,
            block: 1,
        };
        let n = (w * h) as usize;
        let edges = EdgeEvidence {
            map: EdgeMap {
                width: w as usize,
                height: h as usize,
                scale: 1,
                confidence: vec![0.0; n],
                chain: vec![0; n],
                chain_length: Vec::new(),
                blur_px: 0.0,
            },
            length: 50,
        };
        let (cu, cv) = (w as f32 / 2.0, h as f32 / 2.0);
        let points = (0..n as u32)
            .map(|i| {
                let (u, v) = at(i);
                let z = 5.0 - height(u, v);
                ProjectedPoint {
                    pixel: [u as u32, v as u32],
                    p: Point3::new((u - cu) * z / F, (v - cv) * z / F, z),
                }
            })
            .collect();
        let cloud = ProjectedCloud {
            width: w,
            height: h,
            points,
            outside: 0,
            occluded: 0,
        };
        (seg, edges, cloud)
    }

    fn rocks(height: impl Fn(f32, f32) -> f32) -> usize {
        let (seg, edges, cloud) = scene(height);
        let floor = Plane {
            normal: Vector3::new(0.0, 0.0, -1.0),
            d: 5.0,
        };
        let p = ClassifyParams::default();
        classify_regions(&seg, &edges, &cloud, &floor, Some(0.002), &p)
            .regions
            .len()
    }

    #[test]
    fn a_rock_lying_on_a_rock_is_two_rocks_and_a_patch_on_its_top_is_not() {
        // A 3.2 x 1.8 m rock 45 cm high, and on it a rock 1.25 m across
        // whose base lies at 0.8 of the lower one's height (as `simulate
        // scene --stacked` lays them); 1.05 m of it shows, its sides sloping
        // at 35 degrees there: they meet in a step of about 2.5 cm and a
        // bend up of 7-8 cm. The rim of the lower rock around it is highest
        // at its two ends. The segmentation outlines the upper rock (region
        // 3) inside the lower (region 2) on the floor (region 1).
        let (w, h) = (300, 160);
        let q =
            |u: f32, v: f32, a: f32, b: f32| ((u - 150.0) / a).powi(2) + ((v - 80.0) / b).powi(2);
        let lower = |u, v| {
            let q = q(u, v, 130.0, 70.0);
            (q < 1.0).then(|| 0.45 * (1.0 - q).sqrt())
        };
        let upper = |u, v| {
            let q = q(u, v, 50.0, 50.0);
            (q < 1.0).then_some(0.8 * 0.45 + 0.2 * (1.0 - q))
        };
        let stacked = |u, v| {
            let (l, t) = (lower(u, v).unwrap_or(0.0), upper(u, v).unwrap_or(0.0));
            l.max(t)
        };
        // The upper rock shows where it stands above the lower.
        let outline = |u, v| match (lower(u, v), upper(u, v)) {
            (None, _) => 1,
            (Some(l), Some(t)) if t > l => 3,
            _ => 2,
        };
        let floor = Plane {
            normal: Vector3::new(0.0, 0.0, -1.0),
            d: 5.0,
        };
        let p = ClassifyParams::default();
        let classify = |height: &dyn Fn(f32, f32) -> f32| {
            let (seg, edges, cloud) = scene_of(w, h, (outline, 3), height);
            classify_regions(&seg, &edges, &cloud, &floor, Some(0.002), &p)
        };
        let two = classify(&stacked);
        assert_eq!(two.regions.len(), 2, "{:?}", two.regions);
        assert!(
            two.regions.iter().all(|r| r.class == RockClass::Ore),
            "{:?}",
            two.regions
        );
        // The upper rock is the taller, and holds its outline's pixels.
        let shown = (0..w * h)
            .filter(|&i| outline((i % w) as f32, (i / w) as f32) == 3)
            .count() as f64;
        let upper_rock = two
            .regions
            .iter()
            .max_by(|a, b| a.height_m.total_cmp(&b.height_m));
        let area = upper_rock.map_or(0, |r| r.area_px) as f64;
        assert!((area / shown - 1.0).abs() < 0.15, "{area} px for {shown}");
        // The same outline on the lower rock alone (a lit patch of its top,
        // which bends down across it): one rock.
        let one = classify(&|u, v| lower(u, v).unwrap_or(0.0));
        assert_eq!(one.regions.len(), 1, "{:?}", one.regions);
    }

    #[test]
    fn two_touching_domes_are_two_rocks_and_a_ridge_is_one() {
        // Domes 30 cm high, 52 px in radius, either side of the split: they
        // meet on it at the same height (no step) in a crease 12 cm deep.
        let dome = |u: f32, v: f32, cx: f32| {
            let r2 = ((u - cx).powi(2) + (v - 50.0).powi(2)) / (52.0 * 52.0);
            0.3 * (1.0 - r2).max(0.0).sqrt()
        };
        let two = |u: f32, v: f32| dome(u, v, SPLIT - 48.0).max(dome(u, v, SPLIT + 48.0));
        assert_eq!(rocks(two), 2);
        // One tent-shaped rock whose ridge runs along the split: level
        // across it, falling away on both sides.
        let tent = |u: f32, v: f32| {
            let r = ((v - 50.0) / 45.0).abs().max(((u - SPLIT) / 95.0).abs());
            if r < 1.0 {
                0.35 - 0.15 * ((u - SPLIT).abs() / 95.0)
            } else {
                0.0
            }
        };
        assert_eq!(rocks(tent), 1);
    }

    #[test]
    fn labels_in_blocks_give_the_same_rocks_as_pixel_by_pixel() {
        // A dome and a flat rock with a knob, split by the segmentation at
        // an even column: its labels are 2x2 blocks, read either way.
        let (mut seg, edges, cloud) = scene(|u, v| {
            let d = ((u - 50.0).powi(2) + (v - 50.0).powi(2)) / (40.0 * 40.0);
            let dome = 0.3 * (1.0 - d).max(0.0).sqrt();
            let r = ((u - 150.0).powi(2) + (v - 50.0).powi(2)).sqrt();
            let flat = if r < 35.0 {
                0.08 + 0.05 * (1.0 - r / 10.0).max(0.0)
            } else {
                0.0
            };
            dome.max(flat)
        });
        let floor = Plane {
            normal: Vector3::new(0.0, 0.0, -1.0),
            d: 5.0,
        };
        let p = ClassifyParams::default();
        let by_pixel = classify_regions(&seg, &edges, &cloud, &floor, Some(0.002), &p);
        seg.block = 2;
        let by_block = classify_regions(&seg, &edges, &cloud, &floor, Some(0.002), &p);
        assert_eq!(by_pixel.regions.len(), 2, "{:?}", by_pixel.regions);
        assert_eq!(by_block.labels.block, 2);
        assert_eq!(by_pixel.labels.full(), by_block.labels.full());
        assert_eq!(by_pixel.regions, by_block.regions);
    }

    #[test]
    fn a_low_rock_is_taken_whole_not_just_its_top() {
        // The left region is one low, flat rock 8 cm high with a knob to
        // 13 cm: its top clears the 10 cm threshold, most of it does not.
        let low = |u: f32, v: f32| {
            if u < SPLIT {
                let r = ((u - 50.0).powi(2) + (v - 50.0).powi(2)).sqrt();
                0.08 + 0.05 * (1.0 - r / 25.0).max(0.0)
            } else {
                0.0
            }
        };
        let (seg, edges, cloud) = scene(low);
        let floor = Plane {
            normal: Vector3::new(0.0, 0.0, -1.0),
            d: 5.0,
        };
        let p = ClassifyParams::default();
        let c = classify_regions(&seg, &edges, &cloud, &floor, Some(0.002), &p);
        assert_eq!(c.regions.len(), 1, "{:?}", c.regions);
        let area = c.regions[0].area_px as f32;
        assert!(
            area > 0.9 * SPLIT * H as f32,
            "only {area} px of the rock's {} taken",
            SPLIT * H as f32
        );
    }

    #[test]
    fn a_rock_outline_grows_down_its_flanks_to_the_flank_height() {
        // A cone 18 cm high and 40 px (50 cm) in radius inside a region
        // that is mostly floor: only the height map outlines it, down to
        // the circle where the cone is `flank_min_height_m` high.
        let (seg, edges, cloud) = scene(|u, v| {
            let r = ((u - 151.0).powi(2) + (v - 50.0).powi(2)).sqrt();
            0.18 * (1.0 - r / 40.0).max(0.0)
        });
        let floor = Plane {
            normal: Vector3::new(0.0, 0.0, -1.0),
            d: 5.0,
        };
        for flank in [0.02, 0.05] {
            let p = ClassifyParams {
                flank_min_height_m: flank,
                height_threshold_m: 0.07,
                ..Default::default()
            };
            let c = classify_regions(&seg, &edges, &cloud, &floor, Some(0.002), &p);
            assert_eq!(c.regions.len(), 1, "{:?}", c.regions);
            let r = 40.0 * (1.0 - flank / 0.18);
            let want = std::f64::consts::PI * r * r;
            let got = c.regions[0].area_px as f64;
            assert!(
                (got - want).abs() < 0.05 * want,
                "flank {flank} m: {got} px, the cone above it is {want:.0} px"
            );
        }
    }
}

#[cfg(test)]
mod split_tests {
    use super::*;

    /// Basins of a cw x ch height map given per cell (None = no points).
    fn basins(cw: usize, ch: usize, h: impl Fn(usize, usize) -> Option<f64>) -> Vec<u32> {
        basins_by(Saddles::Any, cw, ch, h)
    }

    fn basins_by(
        rule: Saddles,
        cw: usize,
        ch: usize,
        h: impl Fn(usize, usize) -> Option<f64>,
    ) -> Vec<u32> {
        let height: Vec<Option<f64>> = (0..cw * ch).map(|c| h(c % cw, c / cw)).collect();
        let cells: Vec<usize> = (0..cw * ch).filter(|&c| height[c].is_some()).collect();
        let mut grid = vec![u32::MAX; cw * ch];
        for (&c, b) in cells
            .iter()
            .zip(split_at_saddles(&cells, &height, (cw, ch), rule).0)
        {
            grid[c] = b;
        }
        grid
    }

    #[test]
    fn on_a_smooth_surface_a_shallower_saddle_parts_two_rocks() {
        // An 11 cm rock against a 30 cm one, their flanks meeting 7 cm up
        // (the cells'): a saddle 4 cm (37% of the lower top) deep, under
        // SADDLE_DEPTH_M but over TOUCHING_SHARE.
        let h = |x: usize, y: usize| {
            let h = dome(x, y, 10.0, 10.0, 10.0, 0.30).max(dome(x, y, 26.2, 10.0, 8.0, 0.11));
            (h > 0.03).then_some(h)
        };
        assert_eq!(count(&basins_by(Saddles::Any, 40, 20, h)), 1);
        assert_eq!(count(&basins_by(Saddles::Smooth, 40, 20, h)), 2);
        // The ridge of one rock (two facet tops, a 4 cm dip) stays one.
        let ridge = basins_by(Saddles::Smooth, 40, 20, |x, y| {
            let d = dome(x, y, 20.0, 10.0, 16.0, 0.30);
            let dip = 0.04 * (1.0 - ((x as f64 - 20.0).abs() / 3.0).min(1.0));
            let h = d - dip - if x > 20 { 0.03 } else { 0.0 };
            (h > 0.03).then_some(h)
        });
        assert_eq!(count(&ridge), 1);
    }

    /// Cell-median noise of a ToF camera 7 m up (about 4 mm), fixed per cell.
    fn noise(x: usize, y: usize) -> f64 {
        let mut h = (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
        h ^= h >> 29;
        h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        h ^= h >> 32;
        ((h % 1000) as f64 / 1000.0 - 0.5) * 0.008
    }

    /// A heap like the simulator's: stone caps of `spacing` cells on a
    /// jittered lattice over a cone `top` m high and `radius` cells wide,
    /// cells of 2.8 cm (6 px at 7 m).
    fn heap(
        x: usize,
        y: usize,
        (cx, cy): (f64, f64),
        radius: f64,
        top: f64,
        spacing: f64,
    ) -> Option<f64> {
        let cell_m = 0.028;
        let env = |px: f64, py: f64| {
            let r = ((px - cx).powi(2) + (py - cy).powi(2)).sqrt() / radius;
            (top * (1.0 - r)).max(0.0)
        };
        let (px, py) = (x as f64, y as f64);
        let e = env(px, py);
        if e <= 0.0 {
            return None;
        }
        let mut best = (e - 0.35 * spacing * cell_m).max(e.min(0.01));
        let (gx, gy) = ((px / spacing).floor() as i64, (py / spacing).floor() as i64);
        for j in gy - 1..=gy + 1 {
            for i in gx - 1..=gx + 1 {
                let jit = noise(i as usize + 100, j as usize + 100) / 0.008 + 0.5;
                let (sx, sy) = ((i as f64 + jit) * spacing, (j as f64 + 1.0 - jit) * spacing);
                let r = spacing * 0.7;
                let q = ((px - sx).powi(2) + (py - sy).powi(2)) / (r * r);
                let base = env(sx, sy);
                if q < 1.0 && base > 0.0 {
                    best = best.max(base + cell_m * r * (0.8 * (1.0 - q).sqrt() - 0.35));
                }
            }
        }
        Some(best + noise(x, y))
    }

    fn tops(cw: usize, ch: usize, h: impl Fn(usize, usize) -> Option<f64>) -> u32 {
        let height: Vec<Option<f64>> = (0..cw * ch).map(|c| h(c % cw, c / cw)).collect();
        let cells: Vec<usize> = (0..cw * ch).filter(|&c| height[c].is_some()).collect();
        separate_tops(&cells, &height, (cw, ch))
    }

    #[test]
    fn a_rock_has_one_top_two_rocks_two_and_a_heap_over_a_metre_many() {
        use crate::classify::PILE_MIN_TOPS;
        // One convex rock 0.2 m and one 1.2 m across, in the camera's noise.
        for (r, top) in [(3.5, 0.1), (21.0, 0.4)] {
            let one = tops(50, 50, |x, y| {
                let h = dome(x, y, 25.0, 25.0, r, top);
                (h > 0.0).then(|| h + noise(x, y))
            });
            assert_eq!(one, 1, "a rock {r} cells across");
        }
        // Two rocks against each other, their flanks meeting 6 cm up.
        let two = tops(60, 30, |x, y| {
            let h = dome(x, y, 15.0, 15.0, 12.0, 0.3).max(dome(x, y, 37.0, 15.0, 11.0, 0.25));
            (h > 0.0).then(|| h + noise(x, y))
        });
        assert_eq!(two, 2);
        assert!(two < PILE_MIN_TOPS);
        // Heaps 1.2 and 2 m across of 10 cm stones (3.6 cells), 15 and
        // 20 cm high, wherever the stones' lattice falls. (On heaps under a
        // metre the count depends on where the stones fall, 1 to 5 on a
        // 0.9 m one: there the relief and the edges decide.)
        for c in [37.0, 39.0, 41.0, 43.0] {
            for (radius, top) in [(21.0, 0.15), (36.0, 0.2)] {
                let n = tops(80, 80, |x, y| heap(x, y, (c, c), radius, top, 3.6));
                assert!(
                    n >= PILE_MIN_TOPS,
                    "{n} tops on a heap {radius} cells wide at {c}"
                );
            }
        }
    }

    fn count(b: &[u32]) -> usize {
        let mut v: Vec<u32> = b.iter().copied().filter(|&x| x != u32::MAX).collect();
        v.sort();
        v.dedup();
        v.len()
    }

    fn dome(x: usize, y: usize, cx: f64, cy: f64, r: f64, top: f64) -> f64 {
        let d2 = ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)) / (r * r);
        top * (1.0 - d2).max(0.0).sqrt()
    }

    #[test]
    fn two_touching_rocks_are_two_basins_and_facets_or_a_knob_are_one() {
        // Two domes 30 and 25 cm high whose flanks meet 12 cm up.
        let two = basins(40, 20, |x, y| {
            let h = dome(x, y, 10.0, 10.0, 10.0, 0.30).max(dome(x, y, 27.0, 10.0, 9.0, 0.25));
            (h > 0.03).then_some(h)
        });
        assert_eq!(count(&two), 2);
        // The left dome's cells are one basin, the right's another.
        assert_ne!(two[10 * 40 + 10], two[10 * 40 + 27]);
        // One rock with a ridge of two facet tops 3 cm apart in height and
        // a dip of 4 cm between them: one basin.
        let ridge = basins(40, 20, |x, y| {
            let d = dome(x, y, 20.0, 10.0, 16.0, 0.30);
            let dip = 0.04 * (1.0 - ((x as f64 - 20.0).abs() / 3.0).min(1.0));
            let h = d - dip - if x > 20 { 0.03 } else { 0.0 };
            (h > 0.03).then_some(h)
        });
        assert_eq!(count(&ridge), 1);
        // A knob of a few cells 10 cm above a saddle: part of its rock.
        let knob = basins(40, 20, |x, y| {
            let h = dome(x, y, 15.0, 10.0, 12.0, 0.30).max(dome(x, y, 28.0, 10.0, 1.5, 0.25));
            (h > 0.03).then_some(h)
        });
        assert_eq!(count(&knob), 1);
    }

    #[test]
    fn a_rock_leaning_on_a_taller_one_is_two_basins() {
        // A 20 cm rock against a 32 cm one, as in a heavy-dust scene where
        // both were one colour region: their flanks meet 14.5 cm up, a
        // saddle 5.4 cm (27% of the lower top) deep.
        let pair = basins(40, 24, |x, y| {
            let h = dome(x, y, 12.0, 12.0, 10.0, 0.32).max(dome(x, y, 26.5, 12.0, 8.0, 0.20));
            (h > 0.03).then_some(h)
        });
        assert_eq!(count(&pair), 2);
    }

    #[test]
    fn a_pile_of_stones_is_one_basin() {
        // A mound 30 cm high of stones 6 cm apart, each 3 cm proud.
        let pile = basins(60, 60, |x, y| {
            let m = dome(x, y, 30.0, 30.0, 28.0, 0.30);
            let s = 0.03 * ((x as f64 * 1.0).sin() * (y as f64 * 1.0).sin()).abs();
            (m > 0.03).then_some(m + s)
        });
        assert_eq!(count(&pile), 1);
    }

    /// A label image of `w` x `h` from a function.
    fn image(w: usize, h: usize, f: impl Fn(usize, usize) -> u16) -> Vec<u16> {
        (0..w * h).map(|i| f(i % w, i / w)).collect()
    }

    /// `hugging` with each rock's area and bounding box counted here.
    fn hug(labels: &[u16], w: usize, n: usize) -> Vec<usize> {
        let mut a = vec![0u64; n];
        let mut b = vec![[u32::MAX, u32::MAX, 0, 0]; n];
        for (i, &l) in labels.iter().enumerate() {
            if l > 0 {
                let (x, y) = ((i % w) as u32, (i / w) as u32);
                let k = l as usize - 1;
                a[k] += 1;
                b[k] = [
                    b[k][0].min(x),
                    b[k][1].min(y),
                    b[k][2].max(x + 1),
                    b[k][3].max(y + 1),
                ];
            }
        }
        hugging(labels, w, labels.len() / w, &a, &b)
    }

    #[test]
    fn what_a_rock_encloses_is_filled_and_an_open_bay_is_not() {
        // Rock 1: a 20x20 ring with a 6x6 hole holding a pixel of rock 2;
        // rock 3: a C open to the right.
        let labels = image(60, 30, |x, y| {
            let ring = (2..22).contains(&x) && (2..22).contains(&y);
            let hole = (9..15).contains(&x) && (9..15).contains(&y);
            let c = (30..50).contains(&x) && (2..22).contains(&y);
            let bay = (36..50).contains(&x) && (9..15).contains(&y);
            if ring && hole {
                if (x, y) == (11, 11) {
                    2
                } else {
                    0
                }
            } else if ring {
                1
            } else if c && !bay {
                3
            } else {
                0
            }
        });
        let filled = enclosed(&labels, 60, 1, [2, 2, 22, 22]);
        assert_eq!(filled.len(), 35, "the hole but not rock 2's pixel");
        assert!(filled.iter().all(|&i| labels[i] == 0));
        assert!(enclosed(&labels, 60, 3, [30, 2, 50, 22]).is_empty());
    }

    #[test]
    fn a_sliver_along_a_rock_joins_it_and_a_neighbour_rock_does_not() {
        // Rock 1: a 60x60 square; rock 2: a 3 px sliver along its lower
        // edge; rock 3: a 20x20 rock touching rock 1's right side over 8 px.
        let labels = image(120, 80, |x, y| {
            if (10..70).contains(&x) && (10..70).contains(&y) {
                1
            } else if (10..70).contains(&x) && (70..73).contains(&y) {
                2
            } else if (70..90).contains(&x) && (62..82).contains(&y) && y < 80 {
                3
            } else {
                0
            }
        });
        let into = hug(&labels, 120, 3);
        assert_eq!(into, vec![0, 0, 2], "the sliver joins rock 1, rock 3 stays");
        // Two rocks of a size side by side never join, however long they touch.
        let pair = image(100, 40, |x, y| {
            if (5..95).contains(&x) && (5..35).contains(&y) {
                1 + (x >= 50) as u16
            } else {
                0
            }
        });
        assert_eq!(hug(&pair, 100, 2), vec![0, 1]);
    }
}
