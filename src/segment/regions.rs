//! From filtered pixels to regions, as EDISON does after mean-shift:
//! 1. fusion: 8-connected pixels whose filtered colours differ by less than
//!    `FUSE_TOLERANCE` in every channel (the same mode, up to convergence
//!    noise) become one region;
//! 2. transitive closure: adjacent regions whose colours are within half
//!    the range bandwidth (normalised squared distance < 0.25, the L
//!    difference counting double above L = 80, where the eye separates
//!    bright tones more finely) merge, until none do;
//! 3. pruning: regions smaller than the minimum size merge into the adjacent
//!    region closest in colour, until none is left (or it has no neighbour).
//!
//! What "a region's colour" and "closest" mean differs between EDISON and
//! the fast mode: see `Rules`.
//!
//! Then the region adjacency graph with shared boundary lengths, and the
//! per-region statistics the edge-merging stage consumes.

use super::luv::Luv;
use crate::union_find::UnionFind;
use rayon::prelude::*;

/// Statistics of one region (label = index + 1).
#[derive(Clone, Debug, PartialEq)]
pub struct RegionStats {
    pub area: u64,
    /// Mean L*u*v* colour of its pixels' modes (or of its pixels).
    pub mean: Luv,
    /// `[x0, y0, x1, y1]`, inclusive-exclusive.
    pub bbox: [u32; 4],
}

/// Two adjacent regions and the length of their common boundary: the number
/// of 4-adjacent pixel pairs with one pixel in each.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Adjacency {
    pub a: u32,
    pub b: u32,
    pub boundary_px: u32,
}

/// Regions of a label image (labels `1..=stats.len()`), their graph and stats.
#[derive(Clone, Debug, PartialEq)]
pub struct RegionMap {
    pub stats: Vec<RegionStats>,
    /// Sorted by (a, b), a < b.
    pub adjacency: Vec<Adjacency>,
}

/// Squared colour distance with EDISON's weighting: the L difference counts
/// double when the first colour is brighter than L = 80.
pub(crate) fn weighted_dist2(a: &Luv, b: &Luv) -> f32 {
    let wl = if a[0] > 80.0 { 4.0 } else { 1.0 };
    wl * (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
}

/// Per-channel tolerance under which two filtered pixels share a mode.
pub const FUSE_TOLERANCE: f32 = 1.0;

/// Whether two modes are close enough to be one region (see module doc),
/// with the L weighting decided by `a`.
fn close_modes(a: &Luv, b: &Luv, hr: f32) -> bool {
    weighted_dist2(a, b) / (hr * hr) < 0.25
}

/// How the region stage reads the steps where EDISON's code and the fast
/// mode part ways. Exact mode follows EDISON, to be its yardstick; the fast
/// mode keeps what measured better against the true rocks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rules {
    /// EDISON's: a fused region's colour is the mode of its first pixel (in
    /// raster order), two adjacent regions close when the test passes with
    /// either one's L weighting (EDISON visits each pair from both sides),
    /// and pruning picks the neighbour at the least plain distance.
    Edison,
    /// The fast mode's: a region's colour is the mean of its pixels' modes,
    /// the L weighting is the earlier region's, and pruning uses the
    /// weighted distance. On four simulated recordings EDISON's rules
    /// lowered the fast mode's ARI against the truth from 0.27-0.71 to
    /// 0.22-0.38 and its boundary recall from 0.25-0.63 to 0.17-0.39,
    /// nearly all of it from the first-pixel colour (alone: ARI 0.25-0.39):
    /// one pixel's mode is a noisier summary of a region than the mean of
    /// all of them.
    Averaged,
}

impl Rules {
    fn close(self, a: &Luv, b: &Luv, hr: f32) -> bool {
        match self {
            Rules::Edison => close_modes(a, b, hr) || close_modes(b, a, hr),
            Rules::Averaged => close_modes(a, b, hr),
        }
    }

    fn prune_dist2(self, small: &Luv, other: &Luv) -> f32 {
        match self {
            Rules::Edison => (0..3).map(|k| (small[k] - other[k]).powi(2)).sum(),
            Rules::Averaged => weighted_dist2(small, other),
        }
    }
}

/// 8-connected fusion of pixels sharing a mode: labels (1-based, in raster
/// order of each region's first pixel) and the count.
///
/// EDISON grows a region by comparing each neighbour with the pixel being
/// expanded, so a region is exactly a connected component of "8-neighbours
/// whose modes differ by less than `FUSE_TOLERANCE` in every channel"; the
/// order of exploration does not matter. That allows union-find on strips of
/// rows in parallel, stitched along the strip borders afterwards.
pub fn fuse(modes: &[Luv], w: usize, h: usize) -> (Vec<u32>, u32) {
    use rayon::prelude::*;
    assert_eq!(modes.len(), w * h, "a {w}x{h} image has w * h modes");
    if w == 0 || h == 0 {
        return (Vec::new(), 0);
    }
    // Branch-free: neighbours share a mode far more often than not, and
    // the three tests together are cheaper than predicting each.
    let same = |a: &Luv, b: &Luv| {
        ((a[0] - b[0]).abs() < FUSE_TOLERANCE)
            & ((a[1] - b[1]).abs() < FUSE_TOLERANCE)
            & ((a[2] - b[2]).abs() < FUSE_TOLERANCE)
    };
    let strip = (h / (4 * rayon::current_num_threads().max(1))).max(16);
    // Pass 1, strips in parallel: each pixel takes a provisional label
    // (1-based within its strip) from its left or upper neighbours, or a
    // new one; where two of them meet, their labels are joined. Labels are
    // handed out in raster order and a set's root is its smallest label, so
    // a region's root is the label of its first pixel. Pixels copy labels,
    // so finds are needed only where two labels meet, not at every pixel.
    let mut labels = vec![0u32; w * h];
    let parents: Vec<UnionFind> = labels
        .par_chunks_mut(strip * w)
        .enumerate()
        .map(|(k, out)| {
            let m = &modes[k * strip * w..][..out.len()];
            let mut sets = UnionFind::new(1);
            for y in 0..out.len() / w {
                for x in 0..w {
                    let i = y * w + x;
                    let mut label = 0;
                    if x > 0 && same(&m[i], &m[i - 1]) {
                        label = out[i - 1];
                    }
                    if y > 0 {
                        for j in above(i, x, w) {
                            // Equal labels first: in a region's body the
                            // neighbours already carry the pixel's label, and
                            // then the colours need no test.
                            let other = out[j];
                            if other != label && same(&m[i], &m[j]) {
                                label = if label == 0 {
                                    other
                                } else {
                                    sets.union(label, other)
                                };
                            }
                        }
                    }
                    if label == 0 {
                        label = sets.push();
                    }
                    out[i] = label;
                }
            }
            sets
        })
        .collect();
    // Pass 2: the strips' labels in one numbering, joined across the strip
    // borders. A strip's labels follow all earlier strips', so roots stay
    // the smallest label of their set.
    let offsets: Vec<u32> = parents
        .iter()
        .scan(0u32, |o, p| {
            let at = *o;
            *o += p.len() as u32 - 1;
            Some(at)
        })
        .collect();
    let mut joined = vec![0u32];
    for (p, &o) in parents.iter().zip(&offsets) {
        joined.extend(p.parents()[1..].iter().map(|&q| q + o));
    }
    let mut sets = UnionFind::from_parents(joined);
    for k in 1..parents.len() {
        let y = k * strip;
        for x in 0..w {
            let i = y * w + x;
            for j in above(i, x, w) {
                if same(&modes[i], &modes[j]) {
                    let (a, b) = (labels[i] + offsets[k], labels[j] + offsets[k - 1]);
                    sets.union(a, b);
                }
            }
        }
    }
    // Pass 3: roots numbered in label order, which is the raster order of
    // the regions' first pixels. Label 0 is no region: it is set 1 of its
    // own, so every region's number is one less than its set's.
    let (number, sets_n) = sets.number_sets();
    labels
        .par_chunks_mut(strip * w)
        .zip(&offsets)
        .for_each(|(out, &o)| {
            for l in out {
                *l = number[(*l + o) as usize] - 1;
            }
        });
    (labels, sets_n - 1)
}

/// The 8-neighbours in the row above pixel `i` (column `x` of a row `w`
/// wide, not the first row).
fn above(i: usize, x: usize, w: usize) -> std::ops::Range<usize> {
    i - w - x.min(1)..i - w + 1 + (x + 1 < w) as usize
}

/// Rows per work item of the parallel image passes.
const STRIP_ROWS: usize = 64;

/// Slots of `adjacency`'s per-strip pair table (the hash's top 8 bits).
const PAIR_TABLE: usize = 256;

/// Adjacent label pairs (a < b) with their boundary length, from a label
/// image: each 4-neighbour pair of differing labels counts one. Strips of
/// rows are counted in parallel and the counts summed.
pub fn adjacency(labels: &[u32], w: usize) -> Vec<Adjacency> {
    let h = labels.len() / w;
    let strips: Vec<Vec<(u64, u64)>> = (0..h.div_ceil(STRIP_ROWS))
        .into_par_iter()
        .map(|s| {
            // (pair, count): a boundary gives the same pair row after row
            // (or pixel after pixel), so counts gather in a small
            // direct-mapped table first and the sort below orders only
            // what it evicts.
            let mut keys: Vec<(u64, u64)> = Vec::new();
            let mut table = [(u64::MAX, 0u64); PAIR_TABLE];
            let mut count = |k: u64| {
                let slot = &mut table[(k.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 56) as usize];
                if slot.0 == k {
                    slot.1 += 1;
                } else {
                    if slot.1 > 0 {
                        keys.push(*slot);
                    }
                    *slot = (k, 1);
                }
            };
            for y in s * STRIP_ROWS..((s + 1) * STRIP_ROWS).min(h) {
                let row = &labels[y * w..][..w];
                for x in 0..w {
                    let a = row[x];
                    if x + 1 < w && a != row[x + 1] {
                        count(pair_key(a, row[x + 1]));
                    }
                    if y + 1 < h && a != labels[(y + 1) * w + x] {
                        count(pair_key(a, labels[(y + 1) * w + x]));
                    }
                }
            }
            keys.extend(table.into_iter().filter(|e| e.1 > 0));
            keys.sort_unstable_by_key(|e| e.0);
            run_lengths(keys.into_iter())
        })
        .collect();
    adjacencies(strips.into_iter().flatten().collect())
}

/// The key of the unordered label pair (a, b): smaller label high.
fn pair_key(a: u32, b: u32) -> u64 {
    ((a.min(b) as u64) << 32) | a.max(b) as u64
}

/// Adjacencies from (pair key, pixel pairs) counts in any order: counts of
/// the same pair summed, sorted by (a, b).
fn adjacencies(mut counts: Vec<(u64, u64)>) -> Vec<Adjacency> {
    counts.sort_unstable_by_key(|e| e.0);
    run_lengths(counts.into_iter())
        .into_iter()
        .map(|(k, n)| Adjacency {
            a: (k >> 32) as u32,
            b: k as u32,
            boundary_px: n as u32,
        })
        .collect()
}

/// Sums the counts of equal, consecutive keys.
fn run_lengths(sorted: impl Iterator<Item = (u64, u64)>) -> Vec<(u64, u64)> {
    let mut out: Vec<(u64, u64)> = Vec::new();
    for (k, n) in sorted {
        match out.last_mut() {
            Some(e) if e.0 == k => e.1 += n,
            _ => out.push((k, n)),
        }
    }
    out
}

/// Per-region area, mean colour (of `colours`) and bounding box; strips of
/// rows in parallel.
pub fn stats(
    labels: &[u32],
    w: usize,
    n: u32,
    colour: impl Fn(usize) -> Luv + Sync,
) -> Vec<RegionStats> {
    totals(labels, w, n, colour)
        .into_iter()
        .map(RegionStats::of_totals)
        .collect()
}

impl RegionStats {
    /// From an area, a colour sum and a bounding box.
    fn of_totals((area, sum, bbox): (u64, [f64; 3], [u32; 4])) -> RegionStats {
        RegionStats {
            area,
            mean: sum.map(|v| (v / area.max(1) as f64) as f32),
            bbox,
        }
    }
}

/// Area, colour sum and bounding box of each region (index label - 1),
/// accumulated over strips of rows in parallel and summed in strip order, so
/// the sums do not depend on scheduling.
fn totals(
    labels: &[u32],
    w: usize,
    n: u32,
    colour: impl Fn(usize) -> Luv + Sync,
) -> Vec<(u64, [f64; 3], [u32; 4])> {
    type Acc = Vec<(u64, [f64; 3], [u32; 4])>;
    let empty = |len: usize| -> Acc { vec![(0u64, [0.0f64; 3], [u32::MAX, u32::MAX, 0, 0]); len] };
    // Each strip's totals cover only the labels between its smallest and
    // largest: labels follow the raster order of first pixels, so on a
    // frame of many small regions (sensor noise: 245k) a strip holds a
    // narrow range, where tables of all n regions per strip took 29 ms.
    let parts = labels
        .par_chunks(STRIP_ROWS * w)
        .enumerate()
        .map(|(s, ls)| {
            let (lo, hi) = ls
                .iter()
                .fold((u32::MAX, 0), |(lo, hi), &l| (lo.min(l), hi.max(l)));
            let mut acc = empty((hi + 1 - lo) as usize);
            // Row by row (not a division and a remainder per pixel for its
            // x and y), and run by run: a run of one label is summed in
            // registers, pixel after pixel in the same order as before, and
            // its region's entry is touched once.
            for (r, row) in ls.chunks(w).enumerate() {
                let y = (s * STRIP_ROWS + r) as u32;
                let base = y as usize * w;
                let mut x0 = 0;
                while x0 < row.len() {
                    let l = row[x0];
                    let a = &mut acc[(l - lo) as usize];
                    let (mut count, mut sum) = (a.0, a.1);
                    let mut x = x0;
                    while x < row.len() && row[x] == l {
                        let c = colour(base + x);
                        count += 1;
                        for k in 0..3 {
                            sum[k] += c[k] as f64;
                        }
                        x += 1;
                    }
                    let (xa, xb) = (x0 as u32, x as u32);
                    *a = (
                        count,
                        sum,
                        [
                            a.2[0].min(xa),
                            a.2[1].min(y),
                            a.2[2].max(xb),
                            a.2[3].max(y + 1),
                        ],
                    );
                    x0 = x;
                }
            }
            (lo as usize - 1, acc)
        })
        .collect::<Vec<(usize, Acc)>>();
    // The strips are summed region by region, in parallel over ranges of
    // regions: the same additions in the same (strip) order as one fold, but
    // not on one core while the other waits.
    let mut all = empty(n as usize);
    all.par_chunks_mut(1024).enumerate().for_each(|(c, out)| {
        let (start, end) = (c * 1024, c * 1024 + out.len());
        for (first, part) in &parts {
            // The labels this chunk and this strip have in common.
            let (a, b) = (start.max(*first), end.min(first + part.len()));
            for i in a..b.max(a) {
                add_totals(&mut out[i - start], &part[i - first]);
            }
        }
    });
    all
}

/// Adds the totals `y` of part of a region to `x`: areas and colour sums
/// add, boxes join.
fn add_totals(x: &mut (u64, [f64; 3], [u32; 4]), y: &(u64, [f64; 3], [u32; 4])) {
    x.0 += y.0;
    for k in 0..3 {
        x.1[k] += y.1[k];
    }
    x.2 = [
        x.2[0].min(y.2[0]),
        x.2[1].min(y.2[1]),
        x.2[2].max(y.2[2]),
        x.2[3].max(y.2[3]),
    ];
}

/// The region graph while regions merge: area and colour sum per region and
/// the adjacent pairs. Merging happens on the graph, not the image, which is
/// relabelled once at the end: each pass then costs in regions and edges,
/// not in pixels.
///
/// Region `i` (0-based, in fusion order = raster order of first pixel) is
/// represented by its union-find root, always the smallest index of its
/// set, so "smaller id" still means "appears first in raster order".
pub struct MergeGraph {
    rules: Rules,
    area: Vec<u64>,
    sum: Vec<[f64; 3]>,
    /// Adjacent roots (a < b), sorted, without duplicates.
    edges: Vec<(u32, u32)>,
    uf: UnionFind,
    /// Area, sum of the pixels' colours and bounding box of each region as
    /// fused, and the fused regions' adjacency: with the unions, they give
    /// the final region map without another pass over the image.
    fused: Vec<(u64, [f64; 3], [u32; 4])>,
    boundaries: Vec<Adjacency>,
}

impl MergeGraph {
    /// The graph of a label image (labels 1..=n, numbered in raster order
    /// of their first pixel, as `fuse` does) with per-pixel colours; each
    /// region's colour as `rules` say.
    pub fn new(labels: &[u32], w: usize, n: u32, colours: &[Luv], rules: Rules) -> MergeGraph {
        let fused = totals(labels, w, n, |i| colours[i]);
        let (area, mut sum): (Vec<u64>, Vec<[f64; 3]>) = fused.iter().map(|t| (t.0, t.1)).unzip();
        if rules == Rules::Edison {
            // The first pixel's mode, weighted by the area: merged regions
            // average their colours by area, as EDISON's do. Fusion numbers
            // regions in raster order of their first pixel.
            let mut seen = 0;
            for (i, &l) in labels.iter().enumerate() {
                if l as usize > seen {
                    seen = l as usize;
                    sum[seen - 1] = colours[i].map(|v| v as f64 * area[seen - 1] as f64);
                }
            }
        }
        let boundaries = adjacency(labels, w);
        let edges = boundaries.iter().map(|e| (e.a - 1, e.b - 1)).collect();
        MergeGraph {
            rules,
            area,
            sum,
            edges,
            uf: UnionFind::new(n as usize),
            fused,
            boundaries,
        }
    }

    fn mean(&self, i: u32) -> Luv {
        let (s, a) = (self.sum[i as usize], self.area[i as usize].max(1) as f64);
        [(s[0] / a) as f32, (s[1] / a) as f32, (s[2] / a) as f32]
    }

    /// Folds the unions made since the last call into the roots' totals and
    /// the edge list.
    fn contract(&mut self) {
        for i in 0..self.area.len() as u32 {
            let r = self.uf.find(i);
            if r != i && self.area[i as usize] > 0 {
                let (a, s) = (self.area[i as usize], self.sum[i as usize]);
                self.area[r as usize] += a;
                for (t, v) in self.sum[r as usize].iter_mut().zip(s) {
                    *t += v;
                }
                self.area[i as usize] = 0;
                self.sum[i as usize] = [0.0; 3];
            }
        }
        let mut edges: Vec<(u32, u32)> = self
            .edges
            .iter()
            .map(|&(a, b)| {
                let (ra, rb) = (self.uf.find(a), self.uf.find(b));
                (ra.min(rb), ra.max(rb))
            })
            .filter(|(a, b)| a != b)
            .collect();
        edges.sort_unstable();
        edges.dedup();
        self.edges = edges;
    }

    /// Transitive closure: adjacent regions whose mean modes are close (see
    /// module doc) merge. Two passes, as EDISON does in effect: a first pass,
    /// then further passes only until one of them merges something (EDISON's
    /// loop stops at the first repeat that changes the region count).
    /// Merging to a fixed point instead would chain regions along slow colour
    /// gradients, pale rock into floor, beyond what the paper's hr means.
    pub fn closure(&mut self, hr: f32) {
        let mut passes_that_merged = 0;
        for _ in 0..11 {
            if passes_that_merged == 2 {
                return;
            }
            let means: Vec<(u32, u32, Luv, Luv)> = self
                .edges
                .iter()
                .map(|&(a, b)| (a, b, self.mean(a), self.mean(b)))
                .collect();
            let mut merged = false;
            for (a, b, ma, mb) in means {
                if self.rules.close(&ma, &mb, hr) {
                    merged |= self.uf.join(a, b);
                }
            }
            if merged {
                passes_that_merged += 1;
                self.contract();
            }
        }
    }

    /// Merges every region smaller than `min_region` into its neighbour
    /// closest in colour (ties to the one appearing first), pass by pass,
    /// until none is left or a small region has no neighbour.
    pub fn prune(&mut self, min_region: u64) {
        // Per region: the closest neighbour so far (distance, id).
        let mut best = vec![(f32::INFINITY, u32::MAX); self.area.len()];
        for _ in 0..1000 {
            best.fill((f32::INFINITY, u32::MAX));
            for &(a, b) in &self.edges {
                for (small, other) in [(a, b), (b, a)] {
                    if self.area[small as usize] < min_region {
                        let d = self.rules.prune_dist2(&self.mean(small), &self.mean(other));
                        let slot = &mut best[small as usize];
                        if d < slot.0 || (d == slot.0 && other < slot.1) {
                            *slot = (d, other);
                        }
                    }
                }
            }
            let mut merged = false;
            // Small regions in id order, each into its closest neighbour.
            for (small, &(_, other)) in best.iter().enumerate() {
                if other != u32::MAX {
                    merged |= self.uf.join(small as u32, other);
                }
            }
            if !merged {
                return;
            }
            self.contract();
        }
    }

    /// Rewrites `labels` (the image the graph was built from) to the merged
    /// regions, numbered 1.. in raster order of their first pixel, and
    /// returns their count and region map.
    ///
    /// A set's root is its smallest fused label, and fused labels follow
    /// the raster order of their first pixel, so numbering the roots in
    /// order is numbering the merged regions by their first pixel; the
    /// pixels then only look their new label up, in parallel.
    pub fn finish(mut self, labels: &mut [u32]) -> (u32, RegionMap) {
        let (id_of, next) = self.uf.number_sets();
        labels
            .par_iter_mut()
            .for_each(|l| *l = id_of[*l as usize - 1]);
        let mut merged = vec![(0u64, [0.0f64; 3], [u32::MAX, u32::MAX, 0, 0]); next as usize];
        for (i, t) in self.fused.iter().enumerate() {
            add_totals(&mut merged[id_of[i] as usize - 1], t);
        }
        let pairs = self
            .boundaries
            .iter()
            .filter_map(|e| {
                let (a, b) = (id_of[e.a as usize - 1], id_of[e.b as usize - 1]);
                (a != b).then(|| (pair_key(a, b), e.boundary_px as u64))
            })
            .collect();
        let map = RegionMap {
            stats: merged.into_iter().map(RegionStats::of_totals).collect(),
            adjacency: adjacencies(pairs),
        };
        (next, map)
    }
}

impl RegionMap {
    /// The map of this map's image with every pixel replicated 2x2:
    /// replication multiplies areas by 4, coordinates and boundary lengths
    /// by 2, and keeps means, so nothing needs counting at full size.
    pub fn replicated(mut self) -> RegionMap {
        for s in &mut self.stats {
            s.area *= 4;
            s.bbox = s.bbox.map(|v| v * 2);
        }
        for a in &mut self.adjacency {
            a.boundary_px *= 2;
        }
        self
    }

    /// `colour(i)` is the colour of pixel `i` (row-major) the statistics
    /// average.
    pub fn build(
        labels: &[u32],
        w: usize,
        n: u32,
        colour: impl Fn(usize) -> Luv + Sync,
    ) -> RegionMap {
        RegionMap {
            stats: stats(labels, w, n, colour),
            adjacency: adjacency(labels, w),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use std::collections::BTreeMap;

    #[test]
    fn map_of_replicated_labels_equals_the_full_size_count() {
        let (hw, hh) = (13, 9);
        let half: Vec<u32> = (0..hw * hh)
            .map(|i| {
                let (x, y) = (i % hw, i / hw);
                1 + (x / 5 + 3 * (y / 4)) as u32 % 4
            })
            .collect();
        let colours: Vec<Luv> = half.iter().map(|&l| [l as f32 * 10.0, 1.0, -2.0]).collect();
        let (w, h) = (2 * hw, 2 * hh);
        let full: Vec<u32> = (0..w * h)
            .map(|i| half[(i / w / 2) * hw + (i % w) / 2])
            .collect();
        let colour = |i: usize| colours[(i / w / 2) * hw + (i % w) / 2];
        // Counted directly on the full-size image, without RegionMap: areas,
        // mean colours and boxes per label, and 4-adjacent pixel pairs.
        let mut stats: BTreeMap<u32, (u64, [f64; 3], [u32; 4])> = BTreeMap::new();
        let mut pairs: BTreeMap<(u32, u32), u32> = BTreeMap::new();
        for (i, &l) in full.iter().enumerate() {
            let (x, y) = (i % w, i / w);
            let e = stats
                .entry(l)
                .or_insert((0, [0.0; 3], [u32::MAX, u32::MAX, 0, 0]));
            e.0 += 1;
            (0..3).for_each(|k| e.1[k] += colour(i)[k] as f64);
            e.2 = [
                e.2[0].min(x as u32),
                e.2[1].min(y as u32),
                e.2[2].max(x as u32 + 1),
                e.2[3].max(y as u32 + 1),
            ];
            let right = (x + 1 < w).then(|| full[i + 1]);
            let below = (y + 1 < h).then(|| full[i + w]);
            for o in [right, below].into_iter().flatten().filter(|&o| o != l) {
                *pairs.entry((l.min(o), l.max(o))).or_default() += 1;
            }
        }
        let got = RegionMap::build(&half, hw, 4, |i| colours[i]).replicated();
        assert_eq!(got.stats.len(), stats.len());
        for (s, (l, want)) in got.stats.iter().zip(&stats) {
            assert_eq!((s.area, s.bbox), (want.0, want.2), "label {l}");
            for k in 0..3 {
                let mean = want.1[k] / want.0 as f64;
                assert!((s.mean[k] as f64 - mean).abs() < 1e-4, "label {l}");
            }
        }
        let got_pairs: BTreeMap<(u32, u32), u32> = got
            .adjacency
            .iter()
            .map(|a| ((a.a, a.b), a.boundary_px))
            .collect();
        assert_eq!(got_pairs, pairs);
    }

    /// EDISON's fill as written: grow from each unlabelled pixel in raster
    /// order, comparing neighbours with the pixel being expanded.
    fn flood_fill_reference(modes: &[Luv], w: usize, h: usize) -> Vec<u32> {
        let mut labels = vec![0u32; modes.len()];
        let mut next = 0;
        for start in 0..modes.len() {
            if labels[start] != 0 {
                continue;
            }
            next += 1;
            labels[start] = next;
            let mut stack = vec![start];
            while let Some(i) = stack.pop() {
                for j in crate::raster::neighbours8(i, w, h) {
                    if labels[j] == 0
                        && (0..3).all(|k| (modes[j][k] - modes[i][k]).abs() < FUSE_TOLERANCE)
                    {
                        labels[j] = next;
                        stack.push(j);
                    }
                }
            }
        }
        labels
    }

    /// `n` random modes on a coarse grid: channel k takes `levels[k]`
    /// values `step[k]` apart, so that neighbours often fuse.
    fn grid_modes(seed: u64, n: usize, levels: [u32; 3], step: [f32; 3]) -> Vec<Luv> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| std::array::from_fn(|k| rng.gen_range(0..levels[k]) as f32 * step[k]))
            .collect()
    }

    #[test]
    fn stats_over_many_strips_equal_a_direct_count() {
        // Labels far apart in one strip (a region spanning the whole image,
        // small ones below it) and strips with narrow ranges of labels.
        let (w, h) = (37, 5 * STRIP_ROWS + 9);
        let mut modes = grid_modes(3, w * h, [4, 2, 2], [0.7, 1.5, 1.5]);
        for y in 0..h {
            modes[y * w] = [90.0, 0.0, 0.0];
        }
        let (labels, n) = fuse(&modes, w, h);
        let colour = |i: usize| [i as f32 * 0.5, (i % 7) as f32, 1.0];
        let got = stats(&labels, w, n, colour);
        let mut want = vec![(0u64, [0.0f64; 3], [u32::MAX, u32::MAX, 0, 0]); n as usize];
        for (i, &l) in labels.iter().enumerate() {
            let (x, y) = ((i % w) as u32, (i / w) as u32);
            let t = &mut want[l as usize - 1];
            t.0 += 1;
            (0..3).for_each(|k| t.1[k] += colour(i)[k] as f64);
            t.2 = [
                t.2[0].min(x),
                t.2[1].min(y),
                t.2[2].max(x + 1),
                t.2[3].max(y + 1),
            ];
        }
        assert_eq!(
            got[0].bbox,
            [0, 0, 1, h as u32],
            "the column spans every strip"
        );
        for (k, (g, t)) in got.iter().zip(&want).enumerate() {
            assert_eq!((g.area, g.bbox), (t.0, t.2), "region {}", k + 1);
            for c in 0..3 {
                let mean = (t.1[c] / t.0 as f64) as f32;
                assert!(
                    (g.mean[c] - mean).abs() <= 1e-3 * mean.abs().max(1.0),
                    "region {}",
                    k + 1
                );
            }
        }
    }

    #[test]
    fn parallel_fusion_equals_the_flood_fill() {
        // Modes on a coarse grid of few values, so regions span strip
        // borders; a single column and a single row too.
        for (w, h) in [(53, 70), (1, 40), (40, 1), (7, 100)] {
            let modes = grid_modes(7, w * h, [3, 1, 2], [0.7, 0.0, 1.5]);
            let (labels, n) = fuse(&modes, w, h);
            let reference = flood_fill_reference(&modes, w, h);
            assert_eq!(labels, reference, "{w}x{h}");
            assert_eq!(n, *reference.iter().max().unwrap(), "{w}x{h}");
        }
    }

    /// The label of each column of a column-striped image (every pixel of
    /// column x has `columns[x]`) after fusion, then closure at hr 6.5 or,
    /// with `prune_under`, pruning instead.
    fn column_labels(columns: &[Luv], rules: Rules, prune_under: Option<u64>) -> Vec<u32> {
        let (w, h) = (columns.len(), 3);
        let modes: Vec<Luv> = (0..w * h).map(|i| columns[i % w]).collect();
        let (mut labels, n) = fuse(&modes, w, h);
        let mut g = MergeGraph::new(&labels, w, n, &modes, rules);
        match prune_under {
            Some(m) => g.prune(m),
            None => g.closure(6.5),
        }
        g.finish(&mut labels);
        labels.truncate(w);
        labels
    }

    fn count(labels: &[u32]) -> usize {
        labels
            .iter()
            .collect::<std::collections::BTreeSet<_>>()
            .len()
    }

    #[test]
    fn edison_rules_differ_where_edison_does() {
        // A ramp fused into one region (steps under 1.0), then a step to a
        // flat region: by its first pixel (L 50) the ramp is 4.0 from it,
        // beyond hr/2 = 3.25; by its mean (51.2) it is 2.8, within.
        let ramp = [50.0, 50.8, 51.6, 52.4, 54.0, 54.0].map(|l| [l, 0.0, 0.0]);
        assert_eq!(count(&column_labels(&ramp, Rules::Edison, None)), 2);
        assert_eq!(count(&column_labels(&ramp, Rules::Averaged, None)), 1);
        // Bright then darker: with the bright region's L weighting the pair
        // is 4.8 apart, with the darker one's 2.4. EDISON tests the pair from
        // both sides, so it closes.
        let bright = [82.0, 82.0, 79.6, 79.6].map(|l| [l, 0.0, 0.0]);
        assert_eq!(count(&column_labels(&bright, Rules::Edison, None)), 1);
        assert_eq!(count(&column_labels(&bright, Rules::Averaged, None)), 2);
        // A one-column region (3 px, pruned under 4) between a brighter
        // neighbour (3 L units) and a bluer one (5 in u): plainly the
        // brighter one is closer, with L counting double the bluer one is.
        let small = [
            [88.0, 0.0, 0.0],
            [88.0, 0.0, 0.0],
            [85.0, 0.0, 0.0],
            [85.0, 5.0, 0.0],
            [85.0, 5.0, 0.0],
        ];
        let edison = column_labels(&small, Rules::Edison, Some(4));
        assert_eq!(
            edison[2], edison[0],
            "EDISON: plain distance, the brighter side"
        );
        let fast = column_labels(&small, Rules::Averaged, Some(4));
        assert_eq!(
            fast[2], fast[3],
            "fast mode: weighted distance, the bluer side"
        );
    }

    #[test]
    fn the_graphs_map_is_the_map_of_its_labels() {
        let (w, h) = (61, 47);
        let modes: Vec<Luv> = grid_modes(11, w * h, [6, 3, 1], [1.7, 1.2, 0.0])
            .into_iter()
            .map(|m| [40.0 + m[0], m[1], m[2]])
            .collect();
        for rules in [Rules::Edison, Rules::Averaged] {
            let (mut labels, n) = fuse(&modes, w, h);
            let mut g = MergeGraph::new(&labels, w, n, &modes, rules);
            g.closure(6.5);
            g.prune(6);
            let (k, map) = g.finish(&mut labels);
            assert!(k > 1 && k < n, "{rules:?}: {n} fused, {k} kept");
            let direct = RegionMap::build(&labels, w, k, |i| modes[i]);
            assert_eq!(map.adjacency, direct.adjacency, "{rules:?}");
            for (a, b) in map.stats.iter().zip(&direct.stats) {
                assert_eq!((a.area, a.bbox), (b.area, b.bbox), "{rules:?}");
                for c in 0..3 {
                    assert!(
                        (a.mean[c] - b.mean[c]).abs() < 1e-4,
                        "{rules:?}: {a:?} vs {b:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn fusion_closure_and_pruning() {
        // 6x4: left half colour A, right half B, one odd pixel in A.
        let (w, h) = (6, 4);
        let mut modes: Vec<Luv> = (0..w * h)
            .map(|i| {
                if i % w < 3 {
                    [20.0, 0.0, 0.0]
                } else {
                    [60.0, 0.0, 0.0]
                }
            })
            .collect();
        modes[w + 1] = [21.0, 30.0, 0.0];
        let (mut labels, mut n) = fuse(&modes, w, h);
        assert_eq!(n, 3);
        let mut g = MergeGraph::new(&labels, w, n, &modes, Rules::Averaged);
        g.closure(6.5);
        n = g.finish(&mut labels).0;
        assert_eq!(n, 3, "the odd pixel is far in colour from both");
        let mut g = MergeGraph::new(&labels, w, n, &modes, Rules::Averaged);
        g.prune(2);
        n = g.finish(&mut labels).0;
        assert_eq!(n, 2, "the one-pixel region joins its closest neighbour");
        assert_eq!(labels[w + 1], labels[0]);
        let map = RegionMap::build(&labels, w, n, |i| modes[i]);
        assert_eq!(
            map.adjacency,
            vec![Adjacency {
                a: 1,
                b: 2,
                boundary_px: 4
            }]
        );
        assert_eq!(map.stats[0].area, 12);
        assert_eq!(map.stats[1].bbox, [3, 0, 6, 4]);
    }
}
