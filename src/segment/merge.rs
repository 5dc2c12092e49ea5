//! Edge-supported region merging, the paper's answer to mean-shift's
//! over-segmentation, and the edge-length feature that tells piles from ore.
//!
//! For two adjacent regions, n_w counts their common boundary (4-adjacent
//! pixel pairs, one pixel in each) and n_e those of its pairs with an edge
//! pixel within a small tolerance; p_r = n_e / n_w is the boundary's edge
//! support.
//!
//! **The rule: merge when p_r <= t_c.** The source paper's text says "merge
//! if p_r > t_c", which contradicts its own reasoning (and its conclusion's
//! wording): a boundary lined with edges is a real boundary between two
//! objects, and one without edges is mean-shift splitting one surface by
//! shading or texture. oresight follows the reasoning.
//!
//! Pure: labels and edges in, labels and statistics out.

use super::edges::EdgeMap;
use super::regions::{Adjacency, RegionMap, RegionStats};
use rayon::prelude::*;
use std::collections::BTreeMap;

/// Edge support of one boundary between regions `a < b` (labels).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Support {
    pub a: u32,
    pub b: u32,
    /// Boundary length: 4-adjacent pixel pairs, one in each region.
    pub n_w: u32,
    /// Of those, pairs with an edge pixel within the tolerance.
    pub n_e: u32,
}

impl Support {
    pub fn p_r(&self) -> f64 {
        self.n_e as f64 / self.n_w.max(1) as f64
    }
}

/// Full-resolution pixels (`fw` x `fh`) within about `tol` full-resolution
/// pixels (Chebyshev distance) of an edge pixel; on a half-size edge map the
/// tolerance is rounded up to whole edge-map pixels.
pub fn near_edges(edges: &EdgeMap, tol: usize, fw: usize, fh: usize) -> Vec<bool> {
    let near = near_edges_own(edges, tol.div_ceil(edges.scale));
    if edges.scale == 1 {
        return near;
    }
    let (s, ew) = (edges.scale, edges.width);
    let mut out = vec![false; fw * fh];
    out.par_chunks_mut(fw).enumerate().for_each(|(y, row)| {
        let ey = (y / s).min(edges.height - 1);
        for (x, o) in row.iter_mut().enumerate() {
            *o = near[ey * ew + (x / s).min(ew - 1)];
        }
    });
    out
}

/// The same at the edge map's own resolution, `tol` in its pixels.
pub fn near_edges_own(edges: &EdgeMap, tol: usize) -> Vec<bool> {
    let (w, h) = (edges.width, edges.height);
    let mut rows = vec![false; w * h];
    rows.par_chunks_mut(w).enumerate().for_each(|(y, out)| {
        let mut last: Option<usize> = None;
        let row = &edges.chain[y * w..(y + 1) * w];
        // Distance to the nearest edge on the left, then on the right.
        for x in 0..w {
            if row[x] != 0 {
                last = Some(x);
            }
            out[x] = last.is_some_and(|l| x - l <= tol);
        }
        last = None;
        for x in (0..w).rev() {
            if row[x] != 0 {
                last = Some(x);
            }
            out[x] |= last.is_some_and(|l| l - x <= tol);
        }
    });
    let mut out = vec![false; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(y, o)| {
        let (y0, y1) = (y.saturating_sub(tol), (y + tol).min(h - 1));
        for yy in y0..=y1 {
            let r = &rows[yy * w..(yy + 1) * w];
            for (a, &b) in o.iter_mut().zip(r) {
                *a |= b;
            }
        }
    });
    out
}

/// n_w and n_e of every boundary of a label image, sorted by (a, b).
///
/// Each boundary pixel pair becomes one sortable key (a, b, supported), so
/// the counting is a sort and a scan per strip of rows, in parallel.
pub fn boundary_support(labels: &[u32], w: usize, near_edge: &[bool]) -> Vec<Support> {
    let h = labels.len() / w;
    const STRIP: usize = 64;
    let pack =
        |a: u32, b: u32, e: bool| ((a.min(b) as u64) << 33) | ((a.max(b) as u64) << 1) | e as u64;
    let strips: Vec<Vec<Support>> = (0..h.div_ceil(STRIP))
        .into_par_iter()
        .map(|s| {
            let mut keys: Vec<u64> = Vec::new();
            for y in s * STRIP..((s + 1) * STRIP).min(h) {
                for x in 0..w {
                    let i = y * w + x;
                    for (ok, j) in [(x + 1 < w, i + 1), (y + 1 < h, i + w)] {
                        if ok && labels[i] != labels[j] {
                            keys.push(pack(labels[i], labels[j], near_edge[i] || near_edge[j]));
                        }
                    }
                }
            }
            keys.sort_unstable();
            let mut out: Vec<Support> = Vec::new();
            for k in keys {
                let (a, b, e) = (
                    (k >> 33) as u32,
                    ((k >> 1) & 0xffff_ffff) as u32,
                    (k & 1) as u32,
                );
                match out.last_mut() {
                    Some(s) if s.a == a && s.b == b => {
                        s.n_w += 1;
                        s.n_e += e;
                    }
                    _ => out.push(Support {
                        a,
                        b,
                        n_w: 1,
                        n_e: e,
                    }),
                }
            }
            out
        })
        .collect();
    let mut all: Vec<Support> = strips.into_iter().flatten().collect();
    all.sort_unstable_by_key(|s| (s.a, s.b));
    let mut out: Vec<Support> = Vec::with_capacity(all.len());
    for s in all {
        match out.last_mut() {
            Some(o) if o.a == s.a && o.b == s.b => {
                o.n_w += s.n_w;
                o.n_e += s.n_e;
            }
            _ => out.push(s),
        }
    }
    out
}

/// Merges adjacent regions whose boundary has p_r <= t_c, until none has.
///
/// Each round merges a matching of the qualifying pairs, weakest boundary
/// first (ties: longer boundary first), then recomputes p_r of the merged
/// boundaries by summing their counts, which is exact because n_w and n_e
/// are counts of pixel pairs. Returns the new label count and region map;
/// `labels` is rewritten in place (ids 1..=n in order of their smallest
/// original id).
pub fn merge_weak_boundaries(
    labels: &mut [u32],
    map: &RegionMap,
    support: &[Support],
    t_c: f64,
) -> (u32, RegionMap) {
    let n = map.stats.len();
    let mut sets = crate::union_find::UnionFind::new(n);
    let mut graph = BoundaryGraph::new(n, support, t_c);
    let mut taken = vec![false; n];
    loop {
        // The round's matching, weakest boundary first.
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        for k in &graph.weak {
            if !taken[k.a as usize] && !taken[k.b as usize] {
                taken[k.a as usize] = true;
                taken[k.b as usize] = true;
                pairs.push((k.a, k.b));
            }
        }
        if pairs.is_empty() {
            break;
        }
        for (a, b) in pairs {
            (taken[a as usize], taken[b as usize]) = (false, false);
            // The smaller index stays the root: ids keep raster order.
            sets.union(a, b);
            graph.absorb(a, b);
        }
    }
    let (id_of, next) = sets.number_sets();
    labels
        .par_iter_mut()
        .for_each(|l| *l = id_of[*l as usize - 1]);

    let mut stats: Vec<(u64, [f64; 3], [u32; 4])> =
        vec![(0, [0.0; 3], [u32::MAX, u32::MAX, 0, 0]); next as usize];
    for (i, s) in map.stats.iter().enumerate() {
        let t = &mut stats[id_of[i] as usize - 1];
        t.0 += s.area;
        for k in 0..3 {
            t.1[k] += s.mean[k] as f64 * s.area as f64;
        }
        t.2 = [
            t.2[0].min(s.bbox[0]),
            t.2[1].min(s.bbox[1]),
            t.2[2].max(s.bbox[2]),
            t.2[3].max(s.bbox[3]),
        ];
    }
    let mut adjacency: BTreeMap<(u32, u32), u32> = BTreeMap::new();
    for e in &map.adjacency {
        let (a, b) = (id_of[e.a as usize - 1], id_of[e.b as usize - 1]);
        if a != b {
            *adjacency.entry((a.min(b), a.max(b))).or_default() += e.boundary_px;
        }
    }
    let map = RegionMap {
        stats: stats
            .into_iter()
            .map(|(area, sum, bbox)| RegionStats {
                area,
                mean: sum.map(|v| (v / area.max(1) as f64) as f32),
                bbox,
            })
            .collect(),
        adjacency: adjacency
            .into_iter()
            .map(|((a, b), boundary_px)| Adjacency { a, b, boundary_px })
            .collect(),
    };
    (next, map)
}

/// A boundary's place in the merging order: p_r ascending (compared as
/// fractions, exactly), then the longer boundary first, then the regions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct WeakBoundary {
    a: u32,
    b: u32,
    n_w: u64,
    n_e: u64,
}

impl Ord for WeakBoundary {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        (self.n_e * o.n_w)
            .cmp(&(o.n_e * self.n_w))
            .then(o.n_w.cmp(&self.n_w))
            .then((self.a, self.b).cmp(&(o.a, o.b)))
    }
}

impl PartialOrd for WeakBoundary {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}

/// The boundaries between the current regions (0-based ids, each region
/// known by its set's root), with the weak ones (p_r <= t_c) kept in
/// merging order. A merge touches only the absorbed region's boundaries, so
/// a frame whose floor swallows a thousand specks one round at a time costs
/// a thousand small updates, not a thousand passes over every boundary (a
/// dim, gritty 2048x1536 frame: 939 rounds, 66 ms when each round sorted
/// the whole graph again).
struct BoundaryGraph {
    /// Per region: neighbour -> (n_w, n_e) of their common boundary.
    neighbours: Vec<std::collections::HashMap<u32, (u64, u64)>>,
    weak: std::collections::BTreeSet<WeakBoundary>,
    t_c: f64,
}

impl BoundaryGraph {
    fn new(n: usize, support: &[Support], t_c: f64) -> Self {
        let mut g = BoundaryGraph {
            neighbours: vec![Default::default(); n],
            weak: Default::default(),
            t_c,
        };
        for s in support {
            let (a, b) = (s.a - 1, s.b - 1);
            let counts = (s.n_w as u64, s.n_e as u64);
            g.neighbours[a as usize].insert(b, counts);
            g.neighbours[b as usize].insert(a, counts);
            g.mark(a, b, counts, true);
        }
        g
    }

    /// Adds the boundary to the weak set (or takes it out) if it is weak.
    fn mark(&mut self, a: u32, b: u32, (n_w, n_e): (u64, u64), weak: bool) {
        if (n_e as f64) > self.t_c * n_w as f64 {
            return;
        }
        let k = WeakBoundary {
            a: a.min(b),
            b: a.max(b),
            n_w,
            n_e,
        };
        if weak {
            self.weak.insert(k);
        } else {
            self.weak.remove(&k);
        }
    }

    /// Region `b` joins region `a`: its boundaries become `a`'s, summed
    /// with any `a` already has with the same neighbour.
    fn absorb(&mut self, a: u32, b: u32) {
        let gone = std::mem::take(&mut self.neighbours[b as usize]);
        for (c, counts) in gone {
            self.mark(b, c, counts, false);
            self.neighbours[c as usize].remove(&b);
            if c == a {
                continue;
            }
            let old = self.neighbours[a as usize].get(&c).copied();
            if let Some(old) = old {
                self.mark(a, c, old, false);
            }
            let (w0, e0) = old.unwrap_or((0, 0));
            let sum = (w0 + counts.0, e0 + counts.1);
            self.neighbours[a as usize].insert(c, sum);
            self.neighbours[c as usize].insert(a, sum);
            self.mark(a, c, sum, true);
        }
    }
}

/// Upper bounds (exclusive, pixels) of the chain-length histogram bins.
pub const CHAIN_BINS: [u32; 6] = [10, 25, 50, 100, 200, u32::MAX];

/// Edge pixels on and inside one region, by the length of their chain.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct EdgeLengths {
    pub edge_px: u32,
    /// Of those, on chains shorter than the length parameter L.
    pub short_px: u32,
    /// Edge pixels per chain-length bin (`CHAIN_BINS`).
    pub histogram: [u32; 6],
}

impl EdgeLengths {
    /// `edge_short_ratio` of the result spec; `None` without edges.
    pub fn short_ratio(&self) -> Option<f64> {
        (self.edge_px > 0).then(|| self.short_px as f64 / self.edge_px as f64)
    }
}

/// Per region (labels 1..=n of a full-resolution label image `fw` wide),
/// its edge pixels and how many lie on chains shorter than `length`
/// full-resolution pixels. An edge pixel counts for every region within one
/// pixel of it (its own and its 4-neighbours' at full resolution, over the
/// block it covers), so a region's outline counts for it whichever side of
/// the boundary the edge fell on. Counts are in edge-map pixels.
pub fn edge_lengths(
    labels: &[u32],
    fw: usize,
    n: u32,
    edges: &EdgeMap,
    length: u32,
) -> Vec<EdgeLengths> {
    edge_lengths_by(
        |x, y| labels[y * fw + x],
        fw,
        labels.len() / fw,
        n,
        edges,
        length,
    )
}

/// `edge_lengths` over any labelling of the `fw` x `fh` image: `label(x, y)`
/// is the pixel's label (1..=n). Only edge pixels are looked at, so callers
/// with labels of another type need not convert the whole image. Bands of
/// rows in parallel; the counts are integer sums, whatever the order.
pub fn edge_lengths_by(
    label: impl Fn(usize, usize) -> u32 + Sync,
    fw: usize,
    fh: usize,
    n: u32,
    edges: &EdgeMap,
    length: u32,
) -> Vec<EdgeLengths> {
    use rayon::prelude::*;
    const BAND_ROWS: usize = 32;
    let w = edges.width;
    let zero = || vec![EdgeLengths::default(); n as usize];
    if w == 0 {
        return zero();
    }
    edges
        .chain
        .par_chunks(w * BAND_ROWS)
        .enumerate()
        .fold(zero, |mut out, (band, chain)| {
            count_band(
                &label,
                (fw, fh),
                edges,
                length,
                (band * BAND_ROWS, chain),
                &mut out,
            );
            out
        })
        .reduce(zero, |mut a, b| {
            for (x, y) in a.iter_mut().zip(b) {
                x.edge_px += y.edge_px;
                x.short_px += y.short_px;
                for (p, q) in x.histogram.iter_mut().zip(y.histogram) {
                    *p += q;
                }
            }
            a
        })
}

/// `edge_lengths_by` over the edge-map rows from `first_row` whose chain
/// ids are `chain`, added to `out`.
fn count_band(
    label: &impl Fn(usize, usize) -> u32,
    (fw, fh): (usize, usize),
    edges: &EdgeMap,
    length: u32,
    (first_row, chain): (usize, &[u32]),
    out: &mut [EdgeLengths],
) {
    let (w, s) = (edges.width, edges.scale);
    let mut seen: Vec<u32> = Vec::with_capacity(8);
    let pixels = chain
        .chunks(w)
        .zip(first_row..)
        .flat_map(|(row, ey)| row.iter().enumerate().map(move |(ex, &c)| (ex, ey, c)));
    for (ex, ey, c) in pixels {
        if c == 0 {
            continue;
        }
        let len = edges.chain_length[c as usize - 1] * s as u32;
        let bin = CHAIN_BINS.iter().position(|&b| len < b).unwrap_or(5);
        let (x0, y0) = (ex * s, ey * s);
        seen.clear();
        // The block of full-resolution pixels, grown by one (no corners).
        for y in y0.saturating_sub(1)..(y0 + s + 1).min(fh) {
            for x in x0.saturating_sub(1)..(x0 + s + 1).min(fw) {
                let corner = (y + 1 == y0 || y == y0 + s) && (x + 1 == x0 || x == x0 + s);
                let l = label(x, y);
                if !corner && !seen.contains(&l) {
                    seen.push(l);
                }
            }
        }
        for &l in &seen {
            let e = &mut out[l as usize - 1];
            e.edge_px += 1;
            e.short_px += (len < length) as u32;
            e.histogram[bin] += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segment::edges::{detect, EdgeParams};
    use crate::segment::regions::RegionMap;

    /// Four regions in quadrants of a 60x60 image; the vertical boundary at
    /// x = 30 is a real step in the grey image, the horizontal one at y = 30
    /// is not (mean-shift split a flat patch there).
    fn quadrants() -> (Vec<u32>, Vec<f32>, usize) {
        let w = 60;
        let labels = (0..w * w)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                1 + (x >= 30) as u32 + 2 * (y >= 30) as u32
            })
            .collect();
        let grey = (0..w * w)
            .map(|i| if i % w >= 30 { 160.0 } else { 60.0 })
            .collect();
        (labels, grey, w)
    }

    fn merged(labels: &[u32], grey: &[f32], w: usize) -> (Vec<u32>, u32) {
        let edges = detect(grey, w, grey.len() / w, &EdgeParams::default());
        let near = near_edges(&edges, 2, w, grey.len() / w);
        let support = boundary_support(labels, w, &near);
        let n = *labels.iter().max().unwrap();
        let map = RegionMap::build(labels, w, n, |_| [0.0; 3]);
        let mut out = labels.to_vec();
        let (k, _) = merge_weak_boundaries(&mut out, &map, &support, 0.3);
        (out, k)
    }

    #[test]
    fn a_boundary_with_strong_edges_survives_and_a_spurious_one_is_merged() {
        let (labels, grey, w) = quadrants();
        let (out, k) = merged(&labels, &grey, w);
        assert_eq!(k, 2, "left and right halves");
        let at = |x: usize, y: usize| out[y * w + x];
        assert_eq!(at(5, 5), at(5, 55), "spurious boundary merged");
        assert_eq!(at(55, 5), at(55, 55), "spurious boundary merged");
        assert_ne!(at(5, 5), at(55, 5), "edge-backed boundary kept");
    }

    #[test]
    fn merging_does_not_depend_on_label_order() {
        let (labels, grey, w) = quadrants();
        let (a, _) = merged(&labels, &grey, w);
        let permuted: Vec<u32> = labels
            .iter()
            .map(|&l| [3, 4, 1, 2][l as usize - 1])
            .collect();
        let (b, _) = merged(&permuted, &grey, w);
        // Same partition: a bijection between the two labellings.
        let mut pairs = std::collections::BTreeMap::new();
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(*pairs.entry(*x).or_insert(*y), *y);
        }
        let distinct: std::collections::BTreeSet<_> = pairs.values().collect();
        assert_eq!(distinct.len(), pairs.len());
    }

    #[test]
    fn a_boundary_joined_from_several_is_judged_by_their_summed_counts() {
        // Quadrants 1 2 / 3 4. The first round merges 1-2 and 3-4; the
        // boundary left between them is 1-3 (p_r 0.5) plus 2-4 (p_r 0.1):
        // 6 edge pixels of 20, p_r 0.3.
        let (labels, _, w) = quadrants();
        let map = RegionMap::build(&labels, w, 4, |_| [0.0; 3]);
        let support = [(1, 2, 10, 0), (1, 3, 10, 5), (2, 4, 10, 1), (3, 4, 10, 1)]
            .map(|(a, b, n_w, n_e)| Support { a, b, n_w, n_e });
        for (t_c, regions) in [(0.3, 1), (0.29, 2)] {
            let mut out = labels.clone();
            let (k, map) = merge_weak_boundaries(&mut out, &map, &support, t_c);
            assert_eq!(k, regions, "t_c {t_c}");
            assert_eq!(map.stats.len(), regions as usize);
            assert_eq!(out[0], out[w - 1], "t_c {t_c}: 1 and 2 merged");
            assert_eq!(out[w * w - w], out[w * w - 1], "t_c {t_c}: 3 and 4 merged");
        }
    }

    /// The rounds as first written: every round contracts and sorts the
    /// whole boundary list again. Slow, and plainly the rule.
    fn merged_by_whole_rounds(support: &[Support], n: usize, t_c: f64) -> Vec<u32> {
        let mut sets = crate::union_find::UnionFind::new(n);
        let mut current: Vec<(u32, u32, u64, u64)> = support
            .iter()
            .map(|s| (s.a - 1, s.b - 1, s.n_w as u64, s.n_e as u64))
            .collect();
        loop {
            let mut summed: BTreeMap<(u32, u32), (u64, u64)> = BTreeMap::new();
            for &(a, b, w, e) in &current {
                let (a, b) = (sets.find(a), sets.find(b));
                if a != b {
                    let c = summed.entry((a.min(b), a.max(b))).or_default();
                    (c.0, c.1) = (c.0 + w, c.1 + e);
                }
            }
            current = summed
                .iter()
                .map(|(&(a, b), &(w, e))| (a, b, w, e))
                .collect();
            let mut weak: Vec<_> = current
                .iter()
                .filter(|e| e.3 as f64 <= t_c * e.2 as f64)
                .collect();
            if weak.is_empty() {
                return (0..n as u32).map(|i| sets.find(i)).collect();
            }
            weak.sort_by(|x, y| {
                (x.3 * y.2)
                    .cmp(&(y.3 * x.2))
                    .then(y.2.cmp(&x.2))
                    .then((x.0, x.1).cmp(&(y.0, y.1)))
            });
            let mut taken = vec![false; n];
            for &&(a, b, _, _) in &weak {
                if !taken[a as usize] && !taken[b as usize] {
                    (taken[a as usize], taken[b as usize]) = (true, true);
                    sets.union(a, b);
                }
            }
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig {
            cases: 200, ..Default::default()
        })]
        /// Random label images and edge maps: the incremental merging ends
        /// where whole rounds do, region for region.
        #[test]
        fn merging_one_boundary_at_a_time_ends_where_whole_rounds_do(
            cells in proptest::collection::vec(0u32..40, 16 * 16),
            near in proptest::collection::vec(proptest::bool::weighted(0.25), 32 * 32),
            t_c in 0.05f64..0.6,
        ) {
            // 2x2 blocks of random labels, numbered 1..=n in raster order.
            let w = 32;
            let mut ids = std::collections::HashMap::new();
            let labels: Vec<u32> = (0..w * w)
                .map(|i| {
                    let c = cells[(i / w / 2) * 16 + (i % w) / 2];
                    let next = ids.len() as u32 + 1;
                    *ids.entry(c).or_insert(next)
                })
                .collect();
            let n = ids.len();
            let support = boundary_support(&labels, w, &near);
            let map = RegionMap::build(&labels, w, n as u32, |_| [0.0; 3]);
            let mut out = labels.clone();
            merge_weak_boundaries(&mut out, &map, &support, t_c);
            let roots = merged_by_whole_rounds(&support, n, t_c);
            // The same partition: a bijection between roots and labels.
            let mut label_of = BTreeMap::new();
            for (l, o) in labels.iter().zip(&out) {
                let root = roots[*l as usize - 1];
                proptest::prop_assert_eq!(*label_of.entry(root).or_insert(*o), *o);
            }
            let distinct: std::collections::BTreeSet<u32> = label_of.values().copied().collect();
            proptest::prop_assert_eq!(distinct.len(), label_of.len());
        }
    }

    #[test]
    fn support_counts_are_the_boundary_lengths() {
        let (labels, _, w) = quadrants();
        let none = vec![false; labels.len()];
        let s = boundary_support(&labels, w, &none);
        let map = RegionMap::build(&labels, w, 4, |_| [0.0; 3]);
        assert_eq!(s.len(), map.adjacency.len());
        for (s, a) in s.iter().zip(&map.adjacency) {
            assert_eq!((s.a, s.b, s.n_w, s.n_e), (a.a, a.b, a.boundary_px, 0));
        }
    }

    #[test]
    fn many_short_chains_score_higher_than_one_long_outline() {
        // Region 1: a square with a clean outline; region 2: speckled with
        // small blobs, each a short chain.
        let (w, h) = (200, 100);
        let labels: Vec<u32> = (0..w * h).map(|i| 1 + (i % w >= 100) as u32).collect();
        let grey: Vec<f32> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                if x < 100 {
                    if (20..80).contains(&x) && (20..80).contains(&y) {
                        180.0
                    } else {
                        60.0
                    }
                } else if (x % 12) < 4 && (y % 12) < 4 && x > 105 {
                    180.0
                } else {
                    60.0
                }
            })
            .collect();
        let edges = detect(&grey, w, h, &EdgeParams::default());
        let f = edge_lengths(&labels, w, 2, &edges, 50);
        let (ore, pile) = (f[0].short_ratio().unwrap(), f[1].short_ratio().unwrap());
        assert!(ore < 0.2 && pile > 0.8, "ore {ore:.2}, pile {pile:.2}");
        assert!(f[1].histogram[0] + f[1].histogram[1] > f[1].histogram[3..].iter().sum());
    }
}
