//! Scoring one frame's label image and result against the truth.
//!
//! Matching is one-to-one and class-agnostic: pairs of (true instance,
//! predicted region) with IoU >= 0.5, greedily by IoU (above 0.5 a match is
//! unique anyway). Detection per class counts a match as a true positive of
//! class c when both sides are c, so a rock found but called a pile costs
//! both ore recall and pile precision. True instances smaller than
//! `min_truth_px` pixels (slivers cut by the image border) are ignored, and
//! so is a prediction matched to one.

use super::partition::{adjusted_rand_index, variation_of_information, Contingency};
use crate::result::{FrameResult, RockClass};
use nalgebra::Vector3;
use serde::Serialize;

pub const MATCH_IOU: f64 = 0.5;
pub const BOUNDARY_TOLERANCE_PX: usize = 3;
/// A predicted region counts as a piece of a rock when it covers this share.
pub const PIECE_SHARE: f64 = 0.05;

#[derive(Clone, Debug, PartialEq)]
pub struct TruthObject {
    pub id: u32,
    pub class: RockClass,
    pub height_m: f64,
    pub volume_m3: f64,
    pub centroid_m: [f64; 3],
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Match {
    pub truth_id: u32,
    pub region_id: u32,
    pub iou: f64,
    pub truth_class: RockClass,
    pub region_class: RockClass,
    pub height_err_m: f64,
    pub volume_rel_err: f64,
    pub centroid_err_m: f64,
    pub centroid_floor_err_m: f64,
    /// The region's own `confidence`.
    pub confidence: f64,
}

/// Matched regions whose confidence falls in `[lo, hi)` (the last bin
/// includes 1), and how many of them have the true class: what a
/// confidence is worth.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct ReliabilityBin {
    pub lo: f64,
    pub hi: f64,
    pub matched: usize,
    pub class_right: usize,
    pub mean_confidence: Option<f64>,
    pub accuracy: Option<f64>,
}

/// The matches in five bins of confidence, 0-0.2 to 0.8-1.
pub fn reliability(matches: &[&Match]) -> Vec<ReliabilityBin> {
    const BINS: usize = 5;
    (0..BINS)
        .map(|b| {
            let (lo, hi) = (b as f64 / BINS as f64, (b + 1) as f64 / BINS as f64);
            let inside: Vec<&&Match> = matches
                .iter()
                .filter(|m| m.confidence >= lo && (m.confidence < hi || b + 1 == BINS))
                .collect();
            let right = inside
                .iter()
                .filter(|m| m.truth_class == m.region_class)
                .count();
            ReliabilityBin {
                lo,
                hi,
                matched: inside.len(),
                class_right: right,
                mean_confidence: mean(inside.iter().map(|m| m.confidence)),
                accuracy: (!inside.is_empty()).then(|| right as f64 / inside.len() as f64),
            }
        })
        .collect()
}

#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct ClassCounts {
    pub truth: u32,
    pub predicted: u32,
    pub true_positives: u32,
}

impl ClassCounts {
    pub fn precision(&self) -> f64 {
        ratio(self.true_positives, self.predicted)
    }
    pub fn recall(&self) -> f64 {
        ratio(self.true_positives, self.truth)
    }
    pub fn f1(&self) -> f64 {
        let (p, r) = (self.precision(), self.recall());
        if p + r > 0.0 {
            2.0 * p * r / (p + r)
        } else {
            0.0
        }
    }
    fn add(&mut self, o: &ClassCounts) {
        self.truth += o.truth;
        self.predicted += o.predicted;
        self.true_positives += o.true_positives;
    }
}

/// Precision and recall of an empty set are 1 (nothing to find, nothing wrong).
fn ratio(a: u32, b: u32) -> f64 {
    if b == 0 {
        1.0
    } else {
        a as f64 / b as f64
    }
}

/// How well the regions follow the true objects of one kind (or of all).
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct OutlineScores {
    /// Mean number of predicted regions covering >= 5% of a true object.
    pub regions_per_rock: Option<f64>,
    /// Mean share of a true object covered by its largest predicted region.
    pub largest_region_cover: Option<f64>,
    /// Share of the objects' outline pixels with a predicted boundary within
    /// `BOUNDARY_TOLERANCE_PX`.
    pub boundary_recall: Option<f64>,
}

impl OutlineScores {
    fn mean_of<'a>(all: impl Iterator<Item = &'a OutlineScores> + Clone) -> OutlineScores {
        OutlineScores {
            regions_per_rock: mean(all.clone().filter_map(|s| s.regions_per_rock)),
            largest_region_cover: mean(all.clone().filter_map(|s| s.largest_region_cover)),
            boundary_recall: mean(all.filter_map(|s| s.boundary_recall)),
        }
    }
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct FrameScore {
    pub frame: u64,
    pub ari: f64,
    pub vi_bits: f64,
    /// Mean number of predicted regions covering >= 5% of a true rock.
    pub regions_per_rock: Option<f64>,
    /// Mean share of a true rock covered by its largest predicted region.
    pub largest_region_cover: Option<f64>,
    /// Share of true rock outline pixels with a predicted boundary within
    /// `BOUNDARY_TOLERANCE_PX`.
    pub boundary_recall: Option<f64>,
    /// The same three figures over true ore only, and over true piles only:
    /// a pile's outline is the envelope of many stones, which reads quite
    /// differently from one rock's.
    pub ore_outlines: OutlineScores,
    pub pile_outlines: OutlineScores,
    pub ore: ClassCounts,
    pub pile: ClassCounts,
    pub matches: Vec<Match>,
    pub floor_angle_deg: Option<f64>,
    pub floor_dist_m: Option<f64>,
    pub no_depth: NoDepthScore,
}

/// How the result's patches without depth (`no_depth`) meet the truth: a
/// patch holds a rock when at least `NO_DEPTH_HOLDS` of the rock's pixels lie
/// in its box.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct NoDepthScore {
    /// Patches the result lists.
    pub patches: u32,
    /// Patches that hold no true rock or pile (the winze opening, a dark
    /// patch of floor).
    pub on_nothing: u32,
    /// True objects with no match, held by a patch: missed, but not in silence.
    pub missed_flagged: u32,
    /// True objects with no match and no patch: missed in silence.
    pub missed_silent: u32,
}

/// Share of a true object's pixels in a patch's box for the patch to hold it.
pub const NO_DEPTH_HOLDS: f64 = 0.5;

/// Everything known about one frame for scoring.
pub struct FrameInput<'a> {
    /// Image width; both label buffers are row-major of this width.
    pub width: usize,
    pub truth_labels: &'a [u16],
    pub pred_labels: &'a [u16],
    pub truth: &'a [TruthObject],
    /// True floor: unit normal towards the cameras and d (RGB frame).
    pub truth_floor: Option<(Vector3<f64>, f64)>,
    pub result: &'a FrameResult,
    pub min_truth_px: u64,
}

pub fn score_frame(f: &FrameInput) -> FrameScore {
    let c = Contingency::from_labels(
        f.truth_labels.iter().map(|&v| v as u32),
        f.pred_labels.iter().map(|&v| v as u32),
    );
    let ignored = |id: u32| c.truth.get(&id).copied().unwrap_or(0) < f.min_truth_px;
    let truth: Vec<&TruthObject> = f
        .truth
        .iter()
        .filter(|t| c.truth.contains_key(&t.id))
        .collect();
    let (matches, ignored_preds) = match_regions(f, &c, &truth, &ignored);
    let count = |class: RockClass| ClassCounts {
        truth: truth
            .iter()
            .filter(|t| t.class == class && !ignored(t.id))
            .count() as u32,
        predicted: f
            .result
            .regions
            .iter()
            .filter(|r| r.class == class && !ignored_preds.contains(&r.id))
            .count() as u32,
        true_positives: matches
            .iter()
            .filter(|m| m.truth_class == class && m.region_class == class)
            .count() as u32,
    };
    let (floor_angle_deg, floor_dist_m) = floor_errors(f);
    let [all, ore_outlines, pile_outlines] = outline_scores(f, &c, &truth, &ignored);
    let no_depth = no_depth_score(f, &c, &truth, &matches, &ignored);
    FrameScore {
        frame: f.result.frame,
        ari: adjusted_rand_index(&c),
        vi_bits: variation_of_information(&c),
        regions_per_rock: all.regions_per_rock,
        largest_region_cover: all.largest_region_cover,
        boundary_recall: all.boundary_recall,
        ore_outlines,
        pile_outlines,
        ore: count(RockClass::Ore),
        pile: count(RockClass::Pile),
        matches,
        floor_angle_deg,
        floor_dist_m,
        no_depth,
    }
}

/// Which true objects the result's patches without depth hold, and which
/// missed objects none holds.
fn no_depth_score(
    f: &FrameInput,
    c: &Contingency,
    truth: &[&TruthObject],
    matches: &[Match],
    ignored: &dyn Fn(u32) -> bool,
) -> NoDepthScore {
    let boxes = &f.result.no_depth;
    let mut inside: std::collections::HashMap<(usize, u16), u64> = Default::default();
    for (b, n) in boxes.iter().enumerate() {
        let [x0, y0, x1, y1] = n.bbox_px.map(|v| v as usize);
        let rows = f.truth_labels.len() / f.width.max(1);
        for y in y0.min(rows)..y1.min(rows) {
            let row = &f.truth_labels[y * f.width..(y + 1) * f.width];
            for &id in &row[x0.min(f.width)..x1.min(f.width)] {
                if id > 0 {
                    *inside.entry((b, id)).or_default() += 1;
                }
            }
        }
    }
    let holds = |b: usize, id: u32| {
        let total = c.truth.get(&id).copied().unwrap_or(0) as f64;
        let n = inside.get(&(b, id as u16)).copied().unwrap_or(0) as f64;
        total > 0.0 && n >= NO_DEPTH_HOLDS * total
    };
    let scored: Vec<u32> = truth
        .iter()
        .map(|t| t.id)
        .filter(|&id| !ignored(id))
        .collect();
    let missed = scored
        .iter()
        .filter(|&&id| !matches.iter().any(|m| m.truth_id == id));
    let (mut flagged, mut silent) = (0, 0);
    for &id in missed {
        if (0..boxes.len()).any(|b| holds(b, id)) {
            flagged += 1;
        } else {
            silent += 1;
        }
    }
    NoDepthScore {
        patches: boxes.len() as u32,
        on_nothing: (0..boxes.len())
            .filter(|&b| !scored.iter().any(|&id| holds(b, id)))
            .count() as u32,
        missed_flagged: flagged,
        missed_silent: silent,
    }
}

/// Each true object matched to the region it overlaps most (IoU at least
/// `MATCH_IOU`, best pairs first), with the errors of the match; and the
/// regions matched to objects too small to score, which count nowhere.
fn match_regions(
    f: &FrameInput,
    c: &Contingency,
    truth: &[&TruthObject],
    ignored: &dyn Fn(u32) -> bool,
) -> (Vec<Match>, std::collections::HashSet<u32>) {
    let mut candidates: Vec<(f64, u32, u32)> = Vec::new();
    for (&(t, p), _) in c.joint.iter().filter(|((t, p), _)| *t > 0 && *p > 0) {
        let iou = c.iou(t, p);
        if iou >= MATCH_IOU {
            candidates.push((iou, t, p));
        }
    }
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut used_t = std::collections::HashSet::new();
    let mut used_p = std::collections::HashSet::new();
    let mut matches = Vec::new();
    let mut ignored_preds = std::collections::HashSet::new();
    let floor_n = f
        .truth_floor
        .map(|(n, _)| n)
        .or_else(|| f.result.floor.as_ref().map(|fl| Vector3::from(fl.normal)));
    for (iou, t, p) in candidates {
        if used_t.contains(&t) || used_p.contains(&p) {
            continue;
        }
        used_t.insert(t);
        used_p.insert(p);
        if ignored(t) {
            ignored_preds.insert(p);
            continue;
        }
        let (Some(tr), Some(pr)) = (
            truth.iter().find(|o| o.id == t),
            f.result.regions.iter().find(|r| r.id == p),
        ) else {
            continue;
        };
        let d = Vector3::from(pr.centroid_m) - Vector3::from(tr.centroid_m);
        let along_floor = floor_n.map_or(d.norm(), |n| (d - n * n.dot(&d)).norm());
        matches.push(Match {
            truth_id: t,
            region_id: p,
            iou,
            truth_class: tr.class,
            region_class: pr.class,
            height_err_m: (pr.height_m - tr.height_m).abs(),
            volume_rel_err: if tr.volume_m3 > 0.0 {
                (pr.volume_m3 - tr.volume_m3).abs() / tr.volume_m3
            } else {
                0.0
            },
            confidence: pr.confidence,
            centroid_err_m: d.norm(),
            centroid_floor_err_m: along_floor,
        });
    }
    (matches, ignored_preds)
}

/// The fitted floor's angle and distance from the true one, where both are.
fn floor_errors(f: &FrameInput) -> (Option<f64>, Option<f64>) {
    match (&f.truth_floor, &f.result.floor) {
        (Some((n, d)), Some(fl)) => {
            let ne = Vector3::from(fl.normal);
            (
                Some(n.dot(&ne).clamp(-1.0, 1.0).acos().to_degrees()),
                Some((d - fl.d_m).abs()),
            )
        }
        _ => (None, None),
    }
}

/// Outline scores over all scored objects, the ore and the piles.
fn outline_scores(
    f: &FrameInput,
    c: &Contingency,
    truth: &[&TruthObject],
    ignored: &dyn Fn(u32) -> bool,
) -> [OutlineScores; 3] {
    let rocks: Vec<u32> = truth
        .iter()
        .map(|t| t.id)
        .filter(|&id| !ignored(id))
        .collect();
    let pieces = |t: u32| -> (usize, f64) {
        let size = c.truth[&t] as f64;
        let shares: Vec<f64> = c
            .joint
            .iter()
            .filter(|((tt, p), _)| *tt == t && *p > 0)
            .map(|(_, &n)| n as f64 / size)
            .collect();
        (
            shares.iter().filter(|&&s| s >= PIECE_SHARE).count(),
            shares.iter().copied().fold(0.0, f64::max),
        )
    };
    // Over the true objects `pick` says (of those scored).
    let outlines = |pick: &dyn Fn(u32) -> bool| {
        let per: Vec<(usize, f64)> = rocks
            .iter()
            .filter(|&&t| pick(t))
            .map(|&t| pieces(t))
            .collect();
        OutlineScores {
            regions_per_rock: mean(per.iter().map(|p| p.0 as f64)),
            largest_region_cover: mean(per.iter().map(|p| p.1)),
            boundary_recall: boundary_recall_of(
                f.width,
                f.truth_labels,
                f.pred_labels,
                BOUNDARY_TOLERANCE_PX,
                |id| pick(id as u32),
            ),
        }
    };
    let of_class = |class: RockClass| {
        let ids: std::collections::HashSet<u32> = truth
            .iter()
            .filter(|t| t.class == class)
            .map(|t| t.id)
            .collect();
        outlines(&|id| ids.contains(&id))
    };
    [
        outlines(&|id| id > 0),
        of_class(RockClass::Ore),
        of_class(RockClass::Pile),
    ]
}

/// Pixels whose right or lower neighbour carries another label.
pub fn boundary_mask(width: usize, labels: &[u16]) -> Vec<bool> {
    let h = labels.len() / width;
    let mut m = vec![false; labels.len()];
    for y in 0..h {
        for x in 0..width {
            let i = y * width + x;
            if (x + 1 < width && labels[i + 1] != labels[i])
                || (y + 1 < h && labels[i + width] != labels[i])
            {
                m[i] = true;
            }
        }
    }
    m
}

/// Square dilation by `r` pixels, rows then columns.
fn dilate(width: usize, m: &[bool], r: usize) -> Vec<bool> {
    let h = m.len() / width;
    let mut rows = vec![false; m.len()];
    for y in 0..h {
        let line = &m[y * width..(y + 1) * width];
        for x in 0..width {
            let (a, b) = (x.saturating_sub(r), (x + r).min(width - 1));
            rows[y * width + x] = line[a..=b].iter().any(|&v| v);
        }
    }
    let mut out = vec![false; m.len()];
    for y in 0..h {
        let (a, b) = (y.saturating_sub(r), (y + r).min(h - 1));
        for x in 0..width {
            out[y * width + x] = (a..=b).any(|yy| rows[yy * width + x]);
        }
    }
    out
}

/// Share of true outline pixels (boundaries touching a rock, id > 0) with a
/// predicted boundary within `r` pixels; `None` when there is no rock.
pub fn boundary_recall(width: usize, truth: &[u16], pred: &[u16], r: usize) -> Option<f64> {
    boundary_recall_of(width, truth, pred, r, |id| id > 0)
}

/// The same over the outlines of the objects `counts` picks: a boundary
/// pixel counts when either side is one of them.
pub fn boundary_recall_of(
    width: usize,
    truth: &[u16],
    pred: &[u16],
    r: usize,
    counts: impl Fn(u16) -> bool,
) -> Option<f64> {
    outline_share(width, truth, &near_boundaries(width, pred, r), counts)
}

/// Pixels within `r` (Chebyshev) of a boundary of `labels`.
pub fn near_boundaries(width: usize, labels: &[u16], r: usize) -> Vec<bool> {
    dilate(width, &boundary_mask(width, labels), r)
}

/// Share of the true outline pixels of the objects `counts` picks where
/// `mask` holds; `None` when there are none.
pub fn outline_share(
    width: usize,
    truth: &[u16],
    mask: &[bool],
    counts: impl Fn(u16) -> bool,
) -> Option<f64> {
    share_of(&outline_pixels(width, truth, counts), mask)
}

/// Share of the pixels `px` where `mask` holds; `None` when there are none.
pub fn share_of(px: &[usize], mask: &[bool]) -> Option<f64> {
    let hit = px.iter().filter(|&&i| mask[i]).count();
    (!px.is_empty()).then(|| hit as f64 / px.len() as f64)
}

/// The true outline pixels (see [`boundary_mask`]) of the objects `counts`
/// picks: either side of the boundary is one of them.
pub fn outline_pixels(width: usize, truth: &[u16], counts: impl Fn(u16) -> bool) -> Vec<usize> {
    let tb = boundary_mask(width, truth);
    let h = truth.len() / width;
    let mut out = Vec::new();
    for (i, &b) in tb.iter().enumerate() {
        if !b {
            continue;
        }
        let (x, y) = (i % width, i / width);
        let other = if x + 1 < width && truth[i + 1] != truth[i] {
            truth[i + 1]
        } else if y + 1 < h {
            truth[i + width]
        } else {
            0
        };
        if counts(truth[i]) || counts(other) {
            out.push(i);
        }
    }
    out
}

/// Figures over a whole run: counts pooled, errors averaged over matches.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct Overall {
    pub frames: usize,
    pub mean_ari: f64,
    pub mean_vi_bits: f64,
    pub mean_regions_per_rock: Option<f64>,
    pub mean_largest_region_cover: Option<f64>,
    pub mean_boundary_recall: Option<f64>,
    /// Means of the frames' per-class figures.
    pub ore_outlines: OutlineScores,
    pub pile_outlines: OutlineScores,
    pub ore: ClassCounts,
    pub pile: ClassCounts,
    pub ore_precision: f64,
    pub ore_recall: f64,
    pub ore_f1: f64,
    pub pile_precision: f64,
    pub pile_recall: f64,
    pub pile_f1: f64,
    pub matched: usize,
    pub class_accuracy: f64,
    pub mean_iou_matched_ore: Option<f64>,
    pub ore_height_mae_m: Option<f64>,
    pub ore_volume_mean_rel_err: Option<f64>,
    pub ore_centroid_mean_err_m: Option<f64>,
    pub ore_centroid_floor_mean_err_m: Option<f64>,
    pub floor_mean_angle_deg: Option<f64>,
    pub floor_mean_dist_m: Option<f64>,
    /// Class accuracy of the matched regions by their confidence.
    pub reliability: Vec<ReliabilityBin>,
    /// The frames' `no_depth` figures summed.
    pub no_depth: NoDepthScore,
}

fn mean(v: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| s / n as f64)
}

impl Overall {
    pub fn from_frames(frames: &[FrameScore]) -> Overall {
        let mut o = Overall {
            frames: frames.len(),
            ..Default::default()
        };
        for f in frames {
            o.ore.add(&f.ore);
            o.pile.add(&f.pile);
            let (n, m) = (&mut o.no_depth, &f.no_depth);
            n.patches += m.patches;
            n.on_nothing += m.on_nothing;
            n.missed_flagged += m.missed_flagged;
            n.missed_silent += m.missed_silent;
        }
        o.mean_ari = mean(frames.iter().map(|f| f.ari)).unwrap_or(0.0);
        o.mean_vi_bits = mean(frames.iter().map(|f| f.vi_bits)).unwrap_or(0.0);
        o.mean_regions_per_rock = mean(frames.iter().filter_map(|f| f.regions_per_rock));
        o.mean_largest_region_cover = mean(frames.iter().filter_map(|f| f.largest_region_cover));
        o.mean_boundary_recall = mean(frames.iter().filter_map(|f| f.boundary_recall));
        o.ore_outlines = OutlineScores::mean_of(frames.iter().map(|f| &f.ore_outlines));
        o.pile_outlines = OutlineScores::mean_of(frames.iter().map(|f| &f.pile_outlines));
        (o.ore_precision, o.ore_recall, o.ore_f1) = (o.ore.precision(), o.ore.recall(), o.ore.f1());
        (o.pile_precision, o.pile_recall, o.pile_f1) =
            (o.pile.precision(), o.pile.recall(), o.pile.f1());
        let all: Vec<&Match> = frames.iter().flat_map(|f| &f.matches).collect();
        o.matched = all.len();
        o.class_accuracy = if all.is_empty() {
            0.0
        } else {
            all.iter()
                .filter(|m| m.truth_class == m.region_class)
                .count() as f64
                / all.len() as f64
        };
        let ore: Vec<&&Match> = all
            .iter()
            .filter(|m| m.truth_class == RockClass::Ore)
            .collect();
        o.reliability = reliability(&all);
        o.mean_iou_matched_ore = mean(ore.iter().map(|m| m.iou));
        o.ore_height_mae_m = mean(ore.iter().map(|m| m.height_err_m));
        o.ore_volume_mean_rel_err = mean(ore.iter().map(|m| m.volume_rel_err));
        o.ore_centroid_mean_err_m = mean(ore.iter().map(|m| m.centroid_err_m));
        o.ore_centroid_floor_mean_err_m = mean(ore.iter().map(|m| m.centroid_floor_err_m));
        o.floor_mean_angle_deg = mean(frames.iter().filter_map(|f| f.floor_angle_deg));
        o.floor_mean_dist_m = mean(frames.iter().filter_map(|f| f.floor_dist_m));
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reliability_bins_count_right_classes_by_confidence() {
        let m = |confidence: f64, right: bool| Match {
            truth_id: 1,
            region_id: 1,
            iou: 0.9,
            truth_class: RockClass::Ore,
            region_class: if right {
                RockClass::Ore
            } else {
                RockClass::Pile
            },
            height_err_m: 0.0,
            volume_rel_err: 0.0,
            centroid_err_m: 0.0,
            centroid_floor_err_m: 0.0,
            confidence,
        };
        let all = [
            m(0.1, false),
            m(0.3, true),
            m(0.35, false),
            m(0.9, true),
            m(1.0, true),
        ];
        let refs: Vec<&Match> = all.iter().collect();
        let bins = reliability(&refs);
        let got: Vec<(usize, usize)> = bins.iter().map(|b| (b.class_right, b.matched)).collect();
        assert_eq!(got, [(0, 1), (1, 2), (0, 0), (0, 0), (2, 2)]);
        assert_eq!(bins[1].accuracy, Some(0.5));
        assert_eq!(bins[2].accuracy, None);
        assert!((bins[4].mean_confidence.unwrap() - 0.95).abs() < 1e-12);
    }

    #[test]
    fn boundary_recall_tolerates_small_shifts_only() {
        // A 10x10 rock in a 40x30 image; the prediction is shifted by 2 px, then by 6.
        let (w, h) = (40usize, 30usize);
        let square = |dx: usize| -> Vec<u16> {
            (0..w * h)
                .map(|i| {
                    ((10 + dx..20 + dx).contains(&(i % w)) && (10..20).contains(&(i / w))) as u16
                })
                .collect()
        };
        let truth = square(0);
        assert_eq!(boundary_recall(w, &truth, &truth, 0), Some(1.0));
        assert_eq!(boundary_recall(w, &truth, &square(2), 3), Some(1.0));
        assert!(boundary_recall(w, &truth, &square(6), 3).unwrap() < 0.6);
        assert_eq!(boundary_recall(w, &vec![0; w * h], &truth, 3), None);
    }
}
