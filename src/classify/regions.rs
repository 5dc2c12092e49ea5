//! Rocks from image regions (the paper's way): each segmentation region
//! gathers the cloud points that project into it; a region is raised when
//! most of its points stand off the floor (3 cm) and its `height_percentile`
//! height clears `height_threshold_m` (inside a region that is mostly floor,
//! patches of raised 8 px cells stand for a rock the segmentation missed);
//! adjacent raised
//! regions whose surfaces meet without a height step are one rock; every
//! rock is measured and called ore or pile.
//!
//! Continuity rule: along the common boundary of two units, the median
//! heights of touching 8 px cells are compared; the units are one surface
//! when the median step is under `MAX_STEP_M` and the boundary is no crease
//! (both sides rising away from it by more than `MIN_CREASE_M`, as where two
//! rocks touch). One rock split by shading or along a facet ridge shows
//! neither.
//!
//! Ore or pile: a pile's outline and surface are full of short edge chains
//! (`edge_short_ratio` >= `edge_short_ratio_pile`) and it is a low, wide
//! mound (height / longest extent under `pile_height_to_size`). Both rules
//! agreeing decide; otherwise the edge rule wins when it is clear of its
//! threshold by `EDGE_MARGIN`, and the disagreement lowers the confidence.
//! The feature is measured on each rock's own label mask.

use super::geometry::Fragment;
use super::{decide, Classified, ClassifyParams};
use crate::cloud::{Plane, ProjectedCloud};
use crate::result::RockClass;
use crate::segment::merge::edge_lengths_by;
use crate::segment::{EdgeEvidence, Segmentation};
use nalgebra::Point3;
use rayon::prelude::*;
use std::collections::BTreeMap;

/// Largest median height difference across a boundary for one surface.
pub const MAX_STEP_M: f64 = 0.04;
/// Two rocks touching meet in a crease: going `CREASE_CELLS` cells away from
/// the boundary, both surfaces rise by more than this (median). One rock
/// split along a facet ridge falls away or stays level instead.
pub const MIN_CREASE_M: f64 = 0.015;
const CREASE_CELLS: usize = 3;
const CELL_PX: u32 = 8;
/// Points lower than this above the floor are not part of a rock's fragment.
const FRAGMENT_MIN_HEIGHT_M: f64 = 0.03;
/// How far past its threshold edge_short_ratio must be to overrule the
/// flatness rule.
const EDGE_MARGIN: f64 = 0.1;
/// Fewest points for a region's raised/floor vote.
const MIN_REGION_POINTS: usize = 3;

/// Point indices grouped by a key (cell or region), in one allocation:
/// a counting sort, where a `Vec` per cell cost 50k allocations a frame.
struct Buckets {
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Buckets {
    fn new(n: usize, keys: impl Iterator<Item = usize>) -> Buckets {
        // Keys once: a key may be a lookup in a 3 Mpx label image.
        let keys: Vec<u32> = keys.map(|k| k as u32).collect();
        let mut start = vec![0u32; n + 1];
        for &k in &keys {
            start[k as usize + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut items = vec![0u32; start[n] as usize];
        for (i, &k) in keys.iter().enumerate() {
            items[fill[k as usize] as usize] = i as u32;
            fill[k as usize] += 1;
        }
        Buckets { start, items }
    }

    fn get(&self, k: usize) -> &[u32] {
        &self.items[self.start[k] as usize..self.start[k + 1] as usize]
    }
}

fn root(p: &mut [usize], mut i: usize) -> usize {
    while p[i] != i {
        p[i] = p[p[i]];
        i = p[i];
    }
    i
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

pub fn classify_regions(
    seg: &Segmentation,
    edges: &EdgeEvidence,
    cloud: &ProjectedCloud,
    floor: &Plane,
    p: &ClassifyParams,
) -> Classified {
    let (w, h) = (seg.width as usize, seg.height as usize);
    let n = seg.regions as usize;
    // Per point, in parallel: its height, and its region (a read of the
    // 3 Mpx label image per point, the costliest lookup here).
    let heights: Vec<f64> = cloud
        .points
        .par_iter()
        .map(|q| floor.height(&q.p.cast::<f64>()))
        .collect();
    let label_of_px = |x: usize, y: usize| seg.labels[y.min(h - 1) * w + x.min(w - 1)] as usize;
    let region_of: Vec<u32> = cloud
        .points
        .par_iter()
        .map(|q| label_of_px(q.pixel[0] as usize, q.pixel[1] as usize) as u32)
        .collect();
    let members = Buckets::new(n + 1, region_of.iter().map(|&l| l as usize));
    let up = |i: u32| heights[i as usize] > p.height_threshold_m;
    // A region is a unit of its own when it stands off the floor (most of
    // its points above the fragment level) and its top, a high percentile,
    // clears the height threshold: a low rock's flanks are below the
    // threshold, so a majority vote at the threshold would call it floor.
    let whole: Vec<bool> = (0..=n)
        .map(|l| members.get(l))
        .map(|m| {
            if m.len() < MIN_REGION_POINTS
                || 2 * m
                    .iter()
                    .filter(|&&i| heights[i as usize] > FRAGMENT_MIN_HEIGHT_M)
                    .count()
                    <= m.len()
            {
                return false;
            }
            let mut hs: Vec<f64> = m.iter().map(|&i| heights[i as usize]).collect();
            let k = ((hs.len() - 1) as f64 * p.height_percentile / 100.0).round() as usize;
            *hs.select_nth_unstable_by(k, f64::total_cmp).1 > p.height_threshold_m
        })
        .collect();

    // Cells of CELL_PX pixels: their points, median height, and the unit
    // they belong to. A unit is a whole raised region, or, inside a
    // region that is mostly floor (mean-shift joined a faint rock to the
    // floor), a 4-connected patch of raised cells.
    let g = CELL_PX as usize;
    let (cw, ch) = (w.div_ceil(g), h.div_ceil(g));
    let cell_pts = Buckets::new(
        cw * ch,
        cloud
            .points
            .iter()
            .map(|q| (q.pixel[1] as usize / g) * cw + q.pixel[0] as usize / g),
    );
    let cell_label: Vec<usize> = (0..cw * ch)
        .map(|c| label_of_px((c % cw) * g + g / 2, (c / cw) * g + g / 2))
        .collect();
    let cell_height: Vec<Option<f64>> = (0..cw * ch)
        .into_par_iter()
        .map_init(Vec::new, |scratch: &mut Vec<f64>, c| {
            let m = cell_pts.get(c);
            (!m.is_empty()).then(|| {
                scratch.clear();
                scratch.extend(m.iter().map(|&i| heights[i as usize]));
                median(scratch)
            })
        })
        .collect();
    let cell_up: Vec<bool> = (0..cw * ch)
        .into_par_iter()
        .map(|c| cell_pts.get(c))
        .map(|m| !m.is_empty() && 2 * m.iter().filter(|&&i| up(i)).count() > m.len())
        .collect();
    // Unit ids: 1..=n are regions; n+1.. are raised-cell patches.
    let mut unit_of_cell = vec![0usize; cw * ch];
    let mut next_unit = n + 1;
    // The region each cell patch lies in (patch unit n + 1 + k -> [k]).
    let mut patch_region: Vec<usize> = Vec::new();
    for c in 0..cw * ch {
        let l = cell_label[c];
        if whole[l] {
            unit_of_cell[c] = l;
        } else if cell_up[c] && unit_of_cell[c] == 0 {
            let mut stack = vec![c];
            unit_of_cell[c] = next_unit;
            while let Some(k) = stack.pop() {
                let (x, y) = (k % cw, k / cw);
                let nb = [
                    (x > 0).then(|| k - 1),
                    (x + 1 < cw).then(|| k + 1),
                    (y > 0).then(|| k - cw),
                    (y + 1 < ch).then(|| k + cw),
                ];
                for j in nb.into_iter().flatten() {
                    if unit_of_cell[j] == 0 && cell_up[j] && cell_label[j] == l {
                        unit_of_cell[j] = next_unit;
                        stack.push(j);
                    }
                }
            }
            next_unit += 1;
            patch_region.push(l);
        }
    }
    // Units meeting without a height step and without a crease (median
    // over their touching cells) are one surface.
    let mut meets: BTreeMap<(usize, usize), (Vec<f64>, Vec<f64>)> = BTreeMap::new();
    for c in 0..cw * ch {
        let (x, y) = (c % cw, c / cw);
        for (j, d) in [
            ((x + 1 < cw).then(|| c + 1), 1),
            ((y + 1 < ch).then(|| c + cw), cw),
        ] {
            let Some(j) = j else { continue };
            let (a, b) = (unit_of_cell[c], unit_of_cell[j]);
            if a == 0 || b == 0 || a == b {
                continue;
            }
            let (Some(ha), Some(hb)) = (cell_height[c], cell_height[j]) else {
                continue;
            };
            let e = meets.entry((a.min(b), a.max(b))).or_default();
            e.0.push((ha - hb).abs());
            // How much each side rises going away from the boundary.
            let away = CREASE_CELLS * d;
            let inside = |k: Option<usize>, u: usize| {
                k.filter(|&k| k < cw * ch && unit_of_cell[k] == u)
                    .and_then(|k| cell_height[k])
            };
            let (far_a, far_b) = (inside(c.checked_sub(away), a), inside(Some(j + away), b));
            if let (Some(fa), Some(fb)) = (far_a, far_b) {
                e.1.push((fa - ha).min(fb - hb));
            }
        }
    }
    let mut parent: Vec<usize> = (0..next_unit).collect();
    for ((a, b), (mut step, mut rise)) in meets {
        let crease = !rise.is_empty() && median(&mut rise) > MIN_CREASE_M;
        if median(&mut step) < MAX_STEP_M && !crease {
            let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
            if ra != rb {
                parent[ra.max(rb)] = ra.min(rb);
            }
        }
    }
    // Each unit's points: a region's own, or its cells' points inside it.
    let mut unit_pts: Vec<Vec<u32>> = vec![Vec::new(); next_unit];
    for l in 1..=n {
        if whole[l] {
            unit_pts[l] = members.get(l).to_vec();
        }
    }
    for c in 0..cw * ch {
        let u = unit_of_cell[c];
        if u > n {
            let l = cell_label[c];
            unit_pts[u].extend(cell_pts.get(c).iter().filter(|&&i| {
                let q = &cloud.points[i as usize];
                label_of_px(q.pixel[0] as usize, q.pixel[1] as usize) == l
            }));
        }
    }
    // Rocks: groups of units, measured.
    let mut groups: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for u in 1..next_unit {
        if !unit_pts[u].is_empty() {
            groups.entry(root(&mut parent, u)).or_default().push(u);
        }
    }
    let mut rock_of_unit = vec![0u16; next_unit];
    let mut regions = Vec::new();
    for (_, us) in groups {
        // The fragment is what stands on the floor: a region's outline may
        // take in a rim of floor, whose points would widen the extent.
        let pts: Vec<Point3<f64>> = us
            .iter()
            .flat_map(|&u| unit_pts[u].iter())
            .filter(|&&i| heights[i as usize] > FRAGMENT_MIN_HEIGHT_M)
            .map(|&i| cloud.points[i as usize].p.cast::<f64>())
            .collect();
        if pts.len() < p.min_points as usize || regions.len() >= u16::MAX as usize {
            continue;
        }
        let frag = Fragment::measure(&pts, floor, p.height_percentile);
        if frag.height_m < p.height_threshold_m {
            continue;
        }
        let id = (regions.len() + 1) as u16;
        for &u in &us {
            rock_of_unit[u] = id;
        }
        regions.push(decide(id as u32, &frag, pts.len(), p));
    }

    // The label image and pixel statistics, strips of rows in parallel;
    // integer sums, so the result does not depend on scheduling.
    type Stat = (u64, [u32; 4], u64, u64);
    let empty: Stat = (0, [u32::MAX, u32::MAX, 0, 0], 0, 0);
    const STRIP: usize = 64;
    let mut has_patch = vec![false; n + 1];
    for (k, &l) in patch_region.iter().enumerate() {
        has_patch[l] |= rock_of_unit[n + 1 + k] > 0;
    }
    let mut labels = vec![0u16; w * h];
    let strips: Vec<Vec<Stat>> = labels
        .par_chunks_mut(STRIP * w)
        .enumerate()
        .map(|(k, out)| {
            let mut stats = vec![empty; regions.len()];
            // Runs of one label, row by row: this loop sees 3 Mpx, most of
            // them floor. A whole region's run is one rock; a run in a region
            // holding raised patches is split at cell borders.
            for (r, row) in out.chunks_mut(w).enumerate() {
                let y = k * STRIP + r;
                let seg_row = &seg.labels[y * w..(y + 1) * w];
                let cy = (y / g) * cw;
                let mut x = 0;
                while x < w {
                    let l = seg_row[x] as usize;
                    let mut e = x + 1;
                    while e < w && seg_row[e] as usize == l {
                        e += 1;
                    }
                    let mut put = |a: usize, b: usize, id: u16| {
                        if id == 0 {
                            return;
                        }
                        row[a..b].fill(id);
                        let (a, b, yy) = (a as u64, b as u64, y as u64);
                        let s = &mut stats[id as usize - 1];
                        s.0 += b - a;
                        s.1 = [
                            s.1[0].min(a as u32),
                            s.1[1].min(y as u32),
                            s.1[2].max(b as u32),
                            s.1[3].max(y as u32 + 1),
                        ];
                        s.2 += (a + b - 1) * (b - a) / 2;
                        s.3 += yy * (b - a);
                    };
                    if whole[l] {
                        put(x, e, rock_of_unit[l]);
                    } else if has_patch[l] {
                        let mut a = x;
                        while a < e {
                            let b = ((a / g + 1) * g).min(e);
                            let c = cy + a / g;
                            // A patch covers its cells' pixels inside its own region only.
                            if unit_of_cell[c] > n && cell_label[c] == l {
                                put(a, b, rock_of_unit[unit_of_cell[c]]);
                            }
                            a = b;
                        }
                    }
                    x = e;
                }
            }
            stats
        })
        .collect();
    let mut stats = vec![empty; regions.len()];
    for strip in strips {
        for (t, s) in stats.iter_mut().zip(strip) {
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
    }
    for (r, s) in regions.iter_mut().zip(stats) {
        let n = s.0.max(1) as f64;
        r.area_px = s.0;
        r.bbox_px = s.1;
        r.centroid_px = [s.2 as f64 / n, s.3 as f64 / n];
    }
    // The edge feature of each rock over its own outline and surface (the
    // floor is region 1 here), then the edge rule joins the flatness rule.
    let features = edge_lengths_by(
        |i| labels[i] as u32 + 1,
        w,
        h,
        regions.len() as u32 + 1,
        &edges.map,
        edges.length,
    );
    for (k, r) in regions.iter_mut().enumerate() {
        r.edge_short_ratio = features[k + 1].short_ratio();
        let Some(s) = r.edge_short_ratio else {
            continue;
        };
        let by_edges = s >= p.edge_short_ratio_pile;
        let by_shape = r.class == RockClass::Pile;
        if by_edges != by_shape {
            if (s - p.edge_short_ratio_pile).abs() > EDGE_MARGIN {
                r.class = if by_edges {
                    RockClass::Pile
                } else {
                    RockClass::Ore
                };
            }
            r.confidence *= 0.7;
        }
    }
    Classified { regions, labels }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::ProjectedPoint;
    use crate::segment::edges::EdgeMap;
    use nalgebra::{Point2, Point3, Vector3};

    const W: u32 = 200;
    const H: u32 = 100;
    const F: f32 = 400.0;

    /// The segmentation's split, on a cell boundary (8 px cells), so that
    /// the step rule sees no cell mixing both sides.
    const SPLIT: f32 = 104.0;

    /// A 200x100 view straight down from 5 m (1 px = 1.25 cm) of the surface
    /// `height(x_px, y_px)`, split by the segmentation at `SPLIT`.
    fn scene(height: impl Fn(f32, f32) -> f32) -> (Segmentation, EdgeEvidence, ProjectedCloud) {
        let labels = (0..W * H)
            .map(|i| 1 + ((i % W) as f32 >= SPLIT) as u32)
            .collect();
        let seg = Segmentation {
            width: W,
            height: H,
            labels,
            regions: 2,
            method: "test",
            edges: None,
        };
        let n = (W * H) as usize;
        let edges = EdgeEvidence {
            map: EdgeMap {
                width: W as usize,
                height: H as usize,
                scale: 1,
                confidence: vec![0.0; n],
                chain: vec![0; n],
                chain_length: Vec::new(),
            },
            length: 50,
        };
        let points = (0..n)
            .map(|i| {
                let (u, v) = ((i as u32 % W) as f32, (i as u32 / W) as f32);
                let z = 5.0 - height(u, v);
                ProjectedPoint {
                    px: Point2::new(u, v),
                    pixel: [u as u32, v as u32],
                    p: Point3::new((u - 100.0) * z / F, (v - 50.0) * z / F, z),
                }
            })
            .collect();
        let cloud = ProjectedCloud {
            width: W,
            height: H,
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
        let p = ClassifyParams::from(&crate::config::ClassifyConfig::default());
        classify_regions(&seg, &edges, &cloud, &floor, &p)
            .regions
            .len()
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
        let p = ClassifyParams::from(&crate::config::ClassifyConfig::default());
        let c = classify_regions(&seg, &edges, &cloud, &floor, &p);
        assert_eq!(c.regions.len(), 1, "{:?}", c.regions);
        let area = c.regions[0].area_px as f32;
        assert!(
            area > 0.9 * SPLIT * H as f32,
            "only {area} px of the rock's {} taken",
            SPLIT * H as f32
        );
    }
}
