//! From regions and the cloud to rocks: which parts of the image stand above
//! the floor, whether each is one ore or a pile, and its 3D measurements.
//!
//! With the edge stage's evidence (the method), `regions` turns image
//! regions into rocks; its module doc gives the rule. Without it (the
//! whole-frame segmenter), the rule here: the projected cloud
//! is binned into cells of `grid_px` pixels; a cell is raised when most of
//! its points are higher than `height_threshold_m` above the floor; raised
//! cells of the same segmentation region that touch (4-connected) form one
//! candidate; a candidate with fewer than `min_points` points, or whose
//! `height_percentile` height is under the threshold, is floor.
//!
//! Ore or pile, on either path: a pile is many pieces much smaller than the
//! heap, so its surface is rough at the pieces' scale where a rock's is
//! smooth. A rock whose piece-scale relief (`relief`) is at least
//! `pile_relief_ratio` times the floor's in the same frame is a pile,
//! whatever its size; the paper's edge rule decides where the relief
//! cannot (`apply_edge_rule`). On the regions path, a rock whose height map
//! holds `PILE_MIN_TOPS` tops apart is a pile too (`apply_tops_rule`):
//! pieces larger than the relief's quadrics are not rough at its scale,
//! but each has its own top.
//! Pure: plain data in, plain data out.

pub mod geometry;
pub mod regions;
pub mod relief;

use crate::cloud::{Plane, ProjectedCloud};
use crate::result::{RegionResult, RockClass};
use crate::segment::Segmentation;
use geometry::Fragment;
use nalgebra::Point3;
use rayon::prelude::*;

/// The thresholds of this stage: `oresight.toml`'s `[classify]` table, one
/// field each (`config` reads it, this stage only uses it).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ClassifyParams {
    /// Regions whose height is below this are floor, not rock: the least
    /// height, raised on a noisy floor by `height_per_floor_rms`.
    pub height_threshold_m: f64,
    /// A rock stands at least this many times the floor fit's RMS off the
    /// floor: the ToF camera's noise and the floor's own undulation make
    /// raised patches of a few times their RMS, whatever the range and the
    /// camera. 0 = `height_threshold_m` alone.
    pub height_per_floor_rms: f64,
    /// A rock's outline grows over the height map, from its top down its
    /// flanks, while the ground stays higher than this above the floor
    /// plane. Raise it where the floor is rough (spillage, undulation):
    /// floor higher than this next to a rock is taken as part of it.
    pub flank_min_height_m: f64,
    /// A region's height is this percentile of its points' heights (flying
    /// pixels must not make rocks).
    pub height_percentile: f64,
    /// A region needs at least this many ToF points to be measured.
    pub min_points: u32,
    /// Cell size, in RGB pixels, of the height map used to group points.
    pub grid_px: u32,
    /// A rock whose piece-scale relief is this many times the floor's in
    /// the same frame is a pile of small pieces, not one rock, at any size.
    pub pile_relief_ratio: f64,
    /// Edge support ratio above which a region counts as a pile (edge stage).
    pub edge_short_ratio_pile: f64,
    /// Grizzly bar aperture; when set, results say whether a rock passes.
    pub grizzly_aperture_m: Option<f64>,
    /// A patch of the floor this large (square metres) where the ToF camera
    /// returned nothing, with no drop around it, is reported as `no_depth`
    /// (a dark or wet rock there has no height). 0 = not looked for.
    pub no_depth_min_area_m2: f64,
    /// RGB pixel boxes `[x0, y0, x1, y1]` (inclusive-exclusive) where no
    /// depth is expected: the winze opening when its shaft is deeper than
    /// the ToF camera's range. A patch mostly inside them is not reported.
    pub no_depth_ignore_px: Vec<[u32; 4]>,
}

impl Default for ClassifyParams {
    fn default() -> Self {
        ClassifyParams {
            height_threshold_m: 0.03,
            height_per_floor_rms: 8.0,
            flank_min_height_m: 0.02,
            height_percentile: 98.0,
            min_points: 20,
            grid_px: 4,
            pile_relief_ratio: 1.4,
            edge_short_ratio_pile: 0.3,
            grizzly_aperture_m: None,
            no_depth_min_area_m2: 0.01,
            no_depth_ignore_px: Vec::new(),
        }
    }
}

impl ClassifyParams {
    /// These thresholds on a floor whose plane fit leaves `floor_rms_m`:
    /// the height threshold raised to `height_per_floor_rms` times it where
    /// that is more.
    pub fn on_floor(&self, floor_rms_m: f64) -> ClassifyParams {
        let by_noise = self.height_per_floor_rms * floor_rms_m;
        ClassifyParams {
            height_threshold_m: self.height_threshold_m.max(by_noise),
            ..self.clone()
        }
    }
}

/// The rocks of one frame and their label image.
#[derive(Clone, Debug)]
pub struct Classified {
    pub regions: Vec<RegionResult>,
    pub labels: RockLabels,
}

/// A rock label image: the `id` of the rock at each pixel, 0 where none is.
/// Held as `block` x `block` squares of one id (2 when fast mode segmented
/// at half size, so every decision was made per block): expanded to every
/// pixel only where it is written, a 6 MB copy a frame the analysis need
/// not make.
#[derive(Clone, Debug, PartialEq)]
pub struct RockLabels {
    pub width: u32,
    pub height: u32,
    /// Divides `width` and `height`.
    pub block: u32,
    /// Row-major, `width / block` per row.
    pub ids: Vec<u16>,
}

impl RockLabels {
    /// No rock anywhere.
    pub fn empty(width: u32, height: u32) -> RockLabels {
        RockLabels {
            width,
            height,
            block: 1,
            ids: vec![0; width as usize * height as usize],
        }
    }

    pub fn at(&self, x: u32, y: u32) -> u16 {
        let b = self.block;
        self.ids[((y / b) * (self.width / b) + x / b) as usize]
    }

    /// One id per pixel, row-major.
    pub fn full(&self) -> Vec<u16> {
        match self.block {
            1 => self.ids.clone(),
            b => crate::segment::upsample(
                &self.ids,
                (self.width / b) as usize,
                self.width as usize,
                self.height as usize,
                b as usize,
            ),
        }
    }
}

/// Grid of point cells over the RGB image.
struct Cells {
    gw: usize,
    gh: usize,
    g: u32,
    /// Point indices per cell.
    members: Vec<Vec<u32>>,
}

impl Cells {
    fn new(cloud: &ProjectedCloud, g: u32) -> Cells {
        let gw = cloud.width.div_ceil(g) as usize;
        let gh = cloud.height.div_ceil(g) as usize;
        let mut members = vec![Vec::new(); gw * gh];
        for (i, q) in cloud.points.iter().enumerate() {
            let c = (q.pixel[1] as usize / g as usize) * gw + q.pixel[0] as usize / g as usize;
            members[c].push(i as u32);
        }
        Cells { gw, gh, g, members }
    }
}

/// Rocks of one frame: from image regions when the segmentation carries
/// the edge stage's features (`regions::classify_regions`, the method), else
/// from raised cells (the whole-frame stand-in's rule, above).
pub fn classify(
    seg: &Segmentation,
    cloud: &ProjectedCloud,
    floor: &Plane,
    p: &ClassifyParams,
) -> Classified {
    let on_floor = geometry::to_floor(floor);
    let floor_relief = relief::floor_relief_m(
        cloud
            .points
            .par_iter()
            .map(|q| on_floor(&q.p.cast::<f64>())),
    );
    match &seg.edges {
        Some(e) => regions::classify_regions(seg, e, cloud, floor, floor_relief, p),
        None => classify_cells(seg, cloud, floor, floor_relief, p),
    }
}

/// The piece-scale relief of a rock and of the floor in its frame, metres.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Roughness {
    pub rock_m: Option<f64>,
    pub floor_m: Option<f64>,
}

/// The ToF camera's noise is never taken as under a millimetre: against a
/// noiseless floor every rock would be rough.
const FLOOR_RELIEF_MIN_M: f64 = 0.001;

impl Roughness {
    /// Of a fragment's points (RGB frame) in a frame whose floor relief is
    /// `floor_m`.
    pub fn of(points: &[Point3<f64>], floor: &Plane, floor_m: Option<f64>) -> Roughness {
        Roughness {
            rock_m: relief::relief_m(&geometry::floor_coords(points, floor)),
            floor_m,
        }
    }

    pub fn ratio(&self) -> Option<f64> {
        Some(self.rock_m? / self.floor_m?.max(FLOOR_RELIEF_MIN_M))
    }
}

fn classify_cells(
    seg: &Segmentation,
    cloud: &ProjectedCloud,
    floor: &Plane,
    floor_relief: Option<f64>,
    p: &ClassifyParams,
) -> Classified {
    let (w, h) = (seg.width, seg.height);
    let cells = Cells::new(cloud, p.grid_px);
    let heights: Vec<f64> = cloud
        .points
        .iter()
        .map(|q| floor.height(&q.p.cast::<f64>()))
        .collect();
    let raised = raised_cells(&cells, &heights, p.height_threshold_m);
    let groups = raised_groups(seg, &cells, &raised);
    let mut cell_id = vec![0u16; cells.gw * cells.gh];
    let mut regions = Vec::new();
    for (_, (cell_list, pts)) in groups {
        if pts.len() < p.min_points as usize || regions.len() >= u16::MAX as usize {
            continue;
        }
        let points: Vec<Point3<f64>> = pts
            .iter()
            .map(|&i| cloud.points[i as usize].p.cast::<f64>())
            .collect();
        let frag = Fragment::measure(&points, floor, p.height_percentile);
        if frag.height_m < p.height_threshold_m {
            continue;
        }
        let id = (regions.len() + 1) as u16;
        for &c in &cell_list {
            cell_id[c] = id;
        }
        let rough = Roughness::of(&points, floor, floor_relief);
        regions.push(decide(id as u32, &frag, points.len(), rough, p));
    }
    let (labels, stats) = paint_cells(&cells, &cell_id, regions.len(), w, h);
    for (r, s) in regions.iter_mut().zip(stats) {
        r.area_px = s.0;
        r.bbox_px = s.1;
        r.centroid_px = [s.2 / s.0 as f64, s.3 / s.0 as f64];
    }
    Classified {
        regions,
        labels: RockLabels {
            width: w,
            height: h,
            block: 1,
            ids: labels,
        },
    }
}

/// Whether most of each cell's points stand above `threshold_m`; an empty
/// cell (ToF samples are sparser than RGB pixels) follows the majority of
/// its 8 neighbours, and stays unknown without any.
fn raised_cells(cells: &Cells, heights: &[f64], threshold_m: f64) -> Vec<Option<bool>> {
    let n_cells = cells.gw * cells.gh;
    let raised: Vec<Option<bool>> = cells
        .members
        .iter()
        .map(|m| {
            (!m.is_empty()).then(|| {
                let up = m
                    .iter()
                    .filter(|&&i| heights[i as usize] > threshold_m)
                    .count();
                up * 2 > m.len()
            })
        })
        .collect();
    (0..n_cells)
        .map(|c| {
            raised[c].or_else(|| {
                let (mut up, mut known) = (0, 0);
                for j in crate::raster::neighbours8(c, cells.gw, cells.gh) {
                    if let Some(r) = raised[j] {
                        known += 1;
                        up += r as u32;
                    }
                }
                (known > 0).then_some(up * 2 > known)
            })
        })
        .collect()
}

/// The candidates: raised cells of one segmentation region that touch
/// (4-connected), each with its cells and points, by root cell.
fn raised_groups(
    seg: &Segmentation,
    cells: &Cells,
    raised: &[Option<bool>],
) -> std::collections::BTreeMap<u32, (Vec<usize>, Vec<u32>)> {
    let (w, h) = (seg.width, seg.height);
    let n_cells = cells.gw * cells.gh;
    let seg_of_cell = |c: usize| {
        let x = ((c % cells.gw) as u32 * cells.g + cells.g / 2).min(w - 1);
        let y = ((c / cells.gw) as u32 * cells.g + cells.g / 2).min(h - 1);
        seg.label(x, y)
    };
    let mut sets = crate::union_find::UnionFind::new(n_cells);
    for c in 0..n_cells {
        if raised[c] != Some(true) {
            continue;
        }
        let (cx, cy) = (c % cells.gw, c / cells.gw);
        for (nx, ny) in [(cx + 1, cy), (cx, cy + 1)] {
            if nx >= cells.gw || ny >= cells.gh {
                continue;
            }
            let nc = ny * cells.gw + nx;
            if raised[nc] == Some(true) && seg_of_cell(nc) == seg_of_cell(c) {
                sets.union(c as u32, nc as u32);
            }
        }
    }
    // Gather each candidate's cells and points.
    let mut groups: std::collections::BTreeMap<u32, (Vec<usize>, Vec<u32>)> = Default::default();
    for (c, _) in raised.iter().enumerate().filter(|(_, r)| **r == Some(true)) {
        let r = sets.find(c as u32);
        let g = groups.entry(r).or_default();
        g.0.push(c);
        g.1.extend_from_slice(&cells.members[c]);
    }
    groups
}

/// A rock's pixels: their count, bounding box, and sums of x and of y.
type PixelSums = (u64, [u32; 4], f64, f64);

/// The label image at full resolution from each cell's rock, and each
/// rock's pixel statistics.
fn paint_cells(
    cells: &Cells,
    cell_id: &[u16],
    rocks: usize,
    w: u32,
    h: u32,
) -> (Vec<u16>, Vec<PixelSums>) {
    let g = cells.g as usize;
    let mut labels = vec![0u16; (w * h) as usize];
    let mut stats = vec![(0u64, [u32::MAX, u32::MAX, 0u32, 0u32], 0.0f64, 0.0f64); rocks];
    for y in 0..h as usize {
        let row = (y / g) * cells.gw;
        for x in 0..w as usize {
            let id = cell_id[row + x / g];
            labels[y * w as usize + x] = id;
            if id > 0 {
                let s = &mut stats[id as usize - 1];
                s.0 += 1;
                s.1 = [
                    s.1[0].min(x as u32),
                    s.1[1].min(y as u32),
                    s.1[2].max(x as u32 + 1),
                    s.1[3].max(y as u32 + 1),
                ];
                s.2 += x as f64;
                s.3 += y as f64;
            }
        }
    }
    (labels, stats)
}

/// How the edge feature stands to a verdict.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum EdgeVote {
    /// Beyond its margin, on the verdict's side.
    Agrees,
    /// Beyond its margin, on the other side.
    Disagrees,
    /// Missing, or within `EDGE_MARGIN` of its threshold.
    Silent,
}

/// The chance that a verdict is right, read from what decided it: the
/// relief's margin past `pile_relief_ratio` (`|ln(r / t)|`, 0 without a
/// relief), how the edge feature stands to it, and the ToF points behind
/// it. A logistic fitted to 278 matched regions of recordings drawn from
/// the tune split's ranges (`benches/scenes/confidence.sh`: 15 wrong), so
/// on those scenes a confidence c is right about c of the time; never
/// under 0.5, the toss between two classes.
fn verdict_confidence(relief_margin: f64, edges: EdgeVote, points: u32) -> f64 {
    const BIAS: f64 = 0.90;
    const PER_MARGIN: f64 = 0.47;
    const EDGES_AGREE: f64 = 2.18;
    const EDGES_DISAGREE: f64 = -0.87;
    const PER_LN_POINTS: f64 = 0.29;
    let vote = match edges {
        EdgeVote::Agrees => EDGES_AGREE,
        EdgeVote::Disagrees => EDGES_DISAGREE,
        EdgeVote::Silent => 0.0,
    };
    let z = BIAS
        + PER_MARGIN * relief_margin
        + vote
        + PER_LN_POINTS * (points.max(1) as f64 / 100.0).ln();
    (1.0 / (1.0 + (-z).exp())).max(0.5)
}

/// `|ln(ratio / threshold)|`: how far the relief decided, 0 without one.
fn relief_margin(ratio: Option<f64>, p: &ClassifyParams) -> f64 {
    ratio.map_or(0.0, |r| (r.max(1e-9) / p.pile_relief_ratio).ln().abs())
}

pub(crate) fn decide(
    id: u32,
    f: &Fragment,
    n_points: usize,
    rough: Roughness,
    p: &ClassifyParams,
) -> RegionResult {
    let ratio = rough.ratio();
    let pile = ratio.is_some_and(|r| r >= p.pile_relief_ratio);
    RegionResult {
        id,
        class: if pile {
            RockClass::Pile
        } else {
            RockClass::Ore
        },
        area_px: 0,
        bbox_px: [0; 4],
        centroid_px: [0.0; 2],
        points: n_points as u32,
        height_m: f.height_m,
        centroid_m: f.centroid_m,
        size_m: f.size_m,
        volume_m3: f.volume_m3,
        crack_point_m: f.crack_point_m,
        edge_short_ratio: None,
        relief_ratio: ratio,
        tops: None,
        confidence: verdict_confidence(relief_margin(ratio, p), EdgeVote::Silent, n_points as u32),
        crack_normal: Some(f.crack_normal),
        passes_grizzly: p.grizzly_aperture_m.map(|a| passes_grizzly(f.size_m, a)),
    }
}

/// How far past its threshold edge_short_ratio must be to decide.
pub(crate) const EDGE_MARGIN: f64 = 0.1;
/// Relief within this share of its threshold is unsure.
pub(crate) const RELIEF_MARGIN: f64 = 0.15;

/// Chain lengths L an outline must span before its chains say anything
/// against the relief: a rock's outline shorter than a few L is all short
/// chains however well it is found.
pub(crate) const LONG_OUTLINE_CHAINS: f64 = 8.0;

/// The paper's edge rule joins the relief rule: a rock whose outline and
/// surface are mostly short edge chains (`short_ratio`, of its own label
/// mask; L is `length_px`) is a pile. It decides where the relief cannot
/// (too few ToF points, or within `RELIEF_MARGIN` of its threshold) when
/// clear of its own threshold by `EDGE_MARGIN`. A clear relief stands
/// against it, with one exception: short chains over an outline at least
/// `LONG_OUTLINE_CHAINS` L long can only be the pieces of a heap, which
/// the ToF camera may not resolve (1.5-3 cm pieces at 6 m are a pixel).
/// A small rock's outline is all short chains by its size alone, and a
/// pile's smooth outline can be one long chain, so neither the small rock
/// nor the long chains overrule a clear relief. The outline's length is
/// bounded below by a disc's of the same area. Either way the disagreement
/// lowers the confidence.
pub(crate) fn apply_edge_rule(
    r: &mut RegionResult,
    short_ratio: Option<f64>,
    length_px: u32,
    p: &ClassifyParams,
) {
    r.edge_short_ratio = short_ratio;
    let Some(s) = short_ratio else {
        return;
    };
    let by_edges = s >= p.edge_short_ratio_pile;
    let clear = (s - p.edge_short_ratio_pile).abs() > EDGE_MARGIN;
    let margin = relief_margin(r.relief_ratio, p);
    if by_edges == (r.class == RockClass::Pile) {
        let vote = if clear {
            EdgeVote::Agrees
        } else {
            EdgeVote::Silent
        };
        r.confidence = verdict_confidence(margin, vote, r.points);
        return;
    }
    let relief_unsure = r
        .relief_ratio
        .is_none_or(|x| (x / p.pile_relief_ratio - 1.0).abs() < RELIEF_MARGIN);
    let outline_min_px = 2.0 * (std::f64::consts::PI * r.area_px as f64).sqrt();
    let pieces_seen = by_edges && outline_min_px >= LONG_OUTLINE_CHAINS * length_px as f64;
    let vote = if !clear {
        EdgeVote::Silent
    } else if relief_unsure || pieces_seen {
        r.class = if by_edges {
            RockClass::Pile
        } else {
            RockClass::Ore
        };
        // The edges decided; the relief said the other class.
        EdgeVote::Agrees
    } else {
        EdgeVote::Disagrees
    };
    r.confidence = verdict_confidence(margin, vote, r.points);
}

/// A rock with this many tops standing apart (`regions::separate_tops`) is
/// a heap of pieces, at any size: one convex rock has one top, two rocks
/// against each other two. Chosen on the tune split of
/// benches/scenes/split.sh: 3 or 4 tops keep all its 70 ore rocks ore,
/// where 1 cm dips or single-cell tops made 1-3 of them piles.
pub const PILE_MIN_TOPS: u32 = 3;

/// The tops rule: a rock of `PILE_MIN_TOPS` separate tops is a pile,
/// whatever the relief and the edges said. The relief misses a heap whose
/// pieces are larger than its 8 cm quadrics (8-15 cm pieces read 0.9-1.3
/// against the 1.4 threshold); their tops it cannot miss. Where it turns
/// an ore verdict, the confidence is the relief-less one.
/// `None`: the tops are not known (too few cells measured); the rule is
/// silent.
pub(crate) fn apply_tops_rule(r: &mut RegionResult, tops: Option<u32>) {
    r.tops = tops;
    if tops.is_some_and(|t| t >= PILE_MIN_TOPS) && r.class == RockClass::Ore {
        r.class = RockClass::Pile;
        r.confidence = verdict_confidence(0.0, EdgeVote::Silent, r.points);
    }
}

/// Whether a rock of extents `size` (longest, middle on the floor, height)
/// passes the square openings of a grizzly of side `aperture`: its smallest
/// cross-section, the two smaller of its three extents, must fit, so the
/// middle one decides. A slab lying flat is thin but no narrower than it is
/// wide, and a tall rock's height counts as much as its width. Passing
/// diagonally is not counted: the breaker would rather strike a rock that
/// might have passed than leave one that jams the opening.
fn passes_grizzly(size: [f64; 3], aperture: f64) -> bool {
    let mut s = size;
    s.sort_by(f64::total_cmp);
    s[1] < aperture
}

#[cfg(test)]
mod tests {
    use super::geometry::Fragment;
    use super::*;

    /// The default config's thresholds: height 0.03 m (raised to 8 times
    /// the floor's RMS), 20 points, relief
    /// ratio 1.4, short-edge ratio 0.3; no grizzly.
    fn params() -> ClassifyParams {
        ClassifyParams::default()
    }

    fn fragment(height: f64, size: [f64; 3]) -> Fragment {
        Fragment {
            height_m: height,
            centroid_m: [0.1, -0.2, 4.8],
            size_m: size,
            volume_m3: 0.05,
            crack_point_m: [0.12, -0.25, 4.5],
            crack_normal: [0.0, 0.0, -1.0],
        }
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn the_defaults_are_the_thresholds_these_tests_compute_with() {
        let p = params();
        assert_eq!(
            (p.height_threshold_m, p.min_points, p.pile_relief_ratio),
            (0.03, 20, 1.4)
        );
        assert_eq!(p.height_per_floor_rms, 8.0);
        assert_eq!(p.edge_short_ratio_pile, 0.3);
    }

    #[test]
    fn a_noisy_floor_raises_the_height_threshold_and_a_quiet_one_keeps_it() {
        let p = params();
        // 5 mm RMS (5 m below a ToF camera): 4 cm.
        assert!(close(p.on_floor(0.005).height_threshold_m, 0.04));
        // A quiet floor never lowers it under the least height.
        assert!(close(p.on_floor(0.001).height_threshold_m, 0.03));
        let off = ClassifyParams {
            height_per_floor_rms: 0.0,
            ..params()
        };
        assert!(close(off.on_floor(0.02).height_threshold_m, 0.03));
        // Nothing else moves.
        let raised = p.on_floor(0.02);
        assert_eq!(
            ClassifyParams {
                height_threshold_m: p.height_threshold_m,
                ..raised
            },
            p
        );
    }

    /// Relief `rock_mm` on a floor of 2 mm.
    fn rough(rock_mm: f64) -> Roughness {
        Roughness {
            rock_m: Some(rock_mm / 1000.0),
            floor_m: Some(0.002),
        }
    }

    #[test]
    fn decide_makes_rough_surfaces_piles_at_any_size_and_smooth_ones_ore() {
        let p = params();
        // A chunky rock 0.4 m high, 0.5 m long, as smooth as the floor:
        // ratio 1, under the threshold 1.4.
        let r = decide(7, &fragment(0.4, [0.5, 0.4, 0.4]), 100, rough(2.0), &p);
        assert_eq!((r.id, r.class, r.points), (7, RockClass::Ore, 100));
        assert_eq!(r.relief_ratio, Some(1.0));
        let rock_conf = r.confidence;
        assert!(rock_conf > 0.5 && rock_conf < 1.0, "{rock_conf}");
        assert_eq!(r.crack_point_m, [0.12, -0.25, 4.5]);
        assert_eq!(r.passes_grizzly, None);
        // A heap 0.25 m across and a spread 2 m across, both 1.8 times as
        // rough as the floor: piles, whatever their size or steepness; on
        // 50 points less sure than on 500.
        for size in [[0.25, 0.22, 0.11], [2.0, 1.8, 0.15]] {
            let r = decide(1, &fragment(size[2], size), 50, rough(3.6), &p);
            assert_eq!(r.class, RockClass::Pile, "{size:?}");
            let more = decide(1, &fragment(size[2], size), 500, rough(3.6), &p);
            assert!(r.confidence < more.confidence, "{r:?} {more:?}");
        }
        // A lone 0.2 m rock with a floor-like surface stays ore.
        let r = decide(2, &fragment(0.12, [0.2, 0.18, 0.12]), 100, rough(2.2), &p);
        assert_eq!(r.class, RockClass::Ore);
        // Without a relief (too few points) the verdict is ore, the usual
        // class, and less sure than a relief's.
        let none = Roughness::default();
        let r = decide(3, &fragment(0.3, [0.3, 0.3, 0.3]), 100, none, &p);
        assert_eq!((r.class, r.relief_ratio), (RockClass::Ore, None));
        assert!(r.confidence >= 0.5 && r.confidence < rock_conf, "{r:?}");
        // A noiseless floor is taken as 1 mm.
        let clean = Roughness {
            rock_m: Some(0.0015),
            floor_m: Some(0.0),
        };
        assert_eq!(clean.ratio(), Some(1.5));
        // With a grizzly, the verdict comes with the rock.
        let p = ClassifyParams {
            grizzly_aperture_m: Some(0.35),
            ..params()
        };
        let r = decide(4, &fragment(0.3, [0.5, 0.3, 0.3]), 100, rough(2.0), &p);
        assert_eq!(r.passes_grizzly, Some(true));
    }

    #[test]
    fn a_verdict_is_surer_the_clearer_its_relief_the_more_its_points_and_with_its_edges() {
        let c = verdict_confidence;
        for vote in [EdgeVote::Agrees, EdgeVote::Silent, EdgeVote::Disagrees] {
            assert!(c(0.2, vote, 100) < c(0.8, vote, 100), "{vote:?}");
            assert!(c(0.5, vote, 50) < c(0.5, vote, 5000), "{vote:?}");
            for m in [0.0, 0.5, 3.0] {
                let x = c(m, vote, 10);
                assert!((0.5..1.0).contains(&x), "{vote:?} {m}: {x}");
            }
        }
        assert!(c(0.3, EdgeVote::Agrees, 300) > c(0.3, EdgeVote::Silent, 300));
        assert!(c(0.3, EdgeVote::Silent, 300) > c(0.3, EdgeVote::Disagrees, 300));
        // The margin is a factor past the threshold, either way: 1.4 times
        // rougher than a 1.4 threshold is as clear as 1.4 times smoother.
        let p = params();
        assert!(close(
            relief_margin(Some(1.4 * 1.4), &p),
            relief_margin(Some(1.0), &p)
        ));
        assert!(relief_margin(Some(2.8), &p) > relief_margin(Some(1.96), &p));
        assert_eq!(relief_margin(None, &p), 0.0);
    }

    #[test]
    fn three_separate_tops_make_a_pile_and_unknown_tops_say_nothing() {
        let p = params();
        // A smooth surface (relief ratio 1): ore by the relief.
        let ore = decide(1, &fragment(0.2, [1.2, 1.0, 0.2]), 800, rough(2.0), &p);
        assert_eq!(ore.class, RockClass::Ore);
        for (tops, want) in [
            (None, RockClass::Ore),
            (Some(1), RockClass::Ore),
            (Some(PILE_MIN_TOPS - 1), RockClass::Ore),
            (Some(PILE_MIN_TOPS), RockClass::Pile),
        ] {
            let mut r = ore.clone();
            apply_tops_rule(&mut r, tops);
            assert_eq!((r.class, r.tops), (want, tops), "{tops:?} tops");
            if want == RockClass::Pile {
                // The relief said ore: the confidence leaves it out.
                let silent = verdict_confidence(0.0, EdgeVote::Silent, 800);
                assert_eq!(r.confidence, silent);
                assert!(r.confidence < ore.confidence);
            }
        }
        // A pile by its relief stays a pile, as sure as it was.
        let pile = decide(2, &fragment(0.2, [1.2, 1.0, 0.2]), 800, rough(4.0), &p);
        let mut r = pile.clone();
        apply_tops_rule(&mut r, Some(1));
        assert_eq!((r.class, r.confidence), (RockClass::Pile, pile.confidence));
    }

    #[test]
    fn the_edge_rule_decides_only_where_the_relief_is_unsure() {
        let p = params();
        // A rock of 5,000 px: its outline is at least 251 px, five chain
        // lengths of 50 px; one of 13,000 px at least 404 px, eight.
        let rock = |relief: Option<f64>, area_px: u64| {
            let r = Roughness {
                rock_m: relief.map(|x| x * 0.002),
                floor_m: Some(0.002),
            };
            RegionResult {
                area_px,
                ..decide(1, &fragment(0.3, [0.3, 0.25, 0.3]), 100, r, &p)
            }
        };
        use EdgeVote::*;
        for (relief, ratio, want, vote, why) in [
            (
                Some(2.5),
                Some(0.6),
                RockClass::Pile,
                Agrees,
                "both say pile",
            ),
            (Some(1.0), Some(0.1), RockClass::Ore, Agrees, "both say ore"),
            (
                Some(1.0),
                Some(0.9),
                RockClass::Ore,
                Disagrees,
                "a small rock's short chains",
            ),
            (
                Some(2.5),
                Some(0.1),
                RockClass::Pile,
                Disagrees,
                "a clear relief stands",
            ),
            (
                Some(1.3),
                Some(0.45),
                RockClass::Pile,
                Agrees,
                "unsure relief, edges clear",
            ),
            (
                Some(1.5),
                Some(0.15),
                RockClass::Ore,
                Agrees,
                "unsure relief, edges clear: ore",
            ),
            (
                Some(1.3),
                Some(0.35),
                RockClass::Ore,
                Silent,
                "edges within their margin",
            ),
            (
                None,
                Some(0.5),
                RockClass::Pile,
                Agrees,
                "no relief, edges clear",
            ),
            (Some(2.5), None, RockClass::Pile, Silent, "no edge feature"),
        ] {
            let mut r = rock(relief, 5_000);
            apply_edge_rule(&mut r, ratio, 50, &p);
            assert_eq!(r.class, want, "{why}");
            let conf = verdict_confidence(relief_margin(r.relief_ratio, &p), vote, 100);
            assert!(
                close(r.confidence, conf),
                "{why}: confidence {} where {vote:?} gives {conf}",
                r.confidence
            );
            assert_eq!(r.edge_short_ratio, ratio, "{why}");
        }
        // Over an outline eight chains long, short chains are pieces the
        // relief did not resolve; long chains there still do not make a
        // clearly rough surface ore.
        for (relief, ratio, want, why) in [
            (1.0, 0.9, RockClass::Pile, "pieces under the ToF's pixel"),
            (1.0, 0.35, RockClass::Ore, "edges within their margin"),
            (2.5, 0.1, RockClass::Pile, "a pile's outline as one chain"),
        ] {
            let mut r = rock(Some(relief), 13_000);
            apply_edge_rule(&mut r, Some(ratio), 50, &p);
            assert_eq!(r.class, want, "{why}");
        }
    }

    #[test]
    fn a_rock_passes_the_grizzly_when_its_smallest_cross_section_fits() {
        // Extents: longest, middle (on the floor), height; openings 0.35 m.
        for (size, passes, why) in [
            ([0.30, 0.25, 0.20], true, "small all round"),
            ([0.90, 0.30, 0.25], true, "long but thin: end first"),
            ([1.0, 0.6, 0.1], false, "a flat slab wider than the opening"),
            (
                [0.5, 0.3, 0.45],
                false,
                "tall and long: 0.3 x 0.45 does not fit",
            ),
            ([0.3, 0.2, 0.8], true, "a standing pillar goes in end first"),
            (
                [0.4, 0.35, 0.3],
                false,
                "the middle extent at the aperture is stuck",
            ),
        ] {
            assert_eq!(passes_grizzly(size, 0.35), passes, "{why}: {size:?}");
        }
    }

    #[test]
    fn rock_labels_in_blocks_read_and_expand_like_every_pixel() {
        // 6x4 pixels in 2x2 blocks: rock 1 on the left block column, 2 at
        // the bottom right.
        let labels = RockLabels {
            width: 6,
            height: 4,
            block: 2,
            ids: vec![1, 0, 0, 1, 0, 2],
        };
        let full = labels.full();
        assert_eq!(full.len(), 24);
        for y in 0..4 {
            for x in 0..6 {
                let want = match (x / 2, y / 2) {
                    (0, _) => 1,
                    (2, 1) => 2,
                    _ => 0,
                };
                assert_eq!(labels.at(x, y), want, "({x}, {y})");
                assert_eq!(full[(y * 6 + x) as usize], want, "({x}, {y})");
            }
        }
        let none = RockLabels::empty(5, 3);
        assert_eq!(none.full(), vec![0; 15]);
        assert_eq!(none.at(4, 2), 0);
    }
}
