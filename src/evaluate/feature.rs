//! How well a per-region feature separates true ore from true piles: the
//! distributions per class and the threshold with the best balanced
//! accuracy (the mean of ore recall and pile recall).

/// Summary of one class's values.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Distribution {
    pub n: usize,
    pub min: f64,
    pub p25: f64,
    pub median: f64,
    pub p75: f64,
    pub max: f64,
}

impl Distribution {
    pub fn of(values: &[f64]) -> Option<Distribution> {
        if values.is_empty() {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(|a, b| a.total_cmp(b));
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        Some(Distribution {
            n: v.len(),
            min: v[0],
            p25: at(0.25),
            median: at(0.5),
            p75: at(0.75),
            max: v[v.len() - 1],
        })
    }
}

/// The threshold t (pile when value >= t) with the best balanced accuracy,
/// and that accuracy; candidates are midpoints between sorted values.
pub fn best_threshold(ore: &[f64], pile: &[f64]) -> Option<(f64, f64)> {
    if ore.is_empty() || pile.is_empty() {
        return None;
    }
    let mut all: Vec<f64> = ore.iter().chain(pile).copied().collect();
    all.sort_by(|a, b| a.total_cmp(b));
    let mut candidates = vec![all[0] - 1e-9];
    candidates.extend(all.windows(2).map(|p| 0.5 * (p[0] + p[1])));
    candidates.push(all[all.len() - 1] + 1e-9);
    candidates
        .into_iter()
        .map(|t| {
            let ore_right = ore.iter().filter(|&&v| v < t).count() as f64 / ore.len() as f64;
            let pile_right = pile.iter().filter(|&&v| v >= t).count() as f64 / pile.len() as f64;
            (t, 0.5 * (ore_right + pile_right))
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
}

/// `edge_short_ratio` of every true instance of at least `min_px` pixels,
/// measured on its own true mask.
pub fn edge_short_ratios(
    truth_img: &image::ImageBuffer<image::Luma<u16>, Vec<u16>>,
    truth: &[super::scene::TruthObject],
    edges: &crate::segment::edges::EdgeMap,
    length: u32,
    min_px: u64,
) -> Vec<(crate::result::RockClass, f64)> {
    // Truth instances as regions: id + 1 (the floor is region 1).
    let regions: Vec<u32> = truth_img.as_raw().iter().map(|&t| t as u32 + 1).collect();
    let n = regions.iter().copied().max().unwrap_or(1);
    let f =
        crate::segment::merge::edge_lengths(&regions, truth_img.width() as usize, n, edges, length);
    truth
        .iter()
        .filter(|t| {
            let area = truth_img
                .as_raw()
                .iter()
                .filter(|&&v| v as u32 == t.id)
                .count();
            area as u64 >= min_px
        })
        .filter_map(|t| {
            let r = f.get(t.id as usize).and_then(|e| e.short_ratio())?;
            Some((t.class, r))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separable_classes_give_accuracy_one_and_overlap_less() {
        let (t, acc) = best_threshold(&[0.1, 0.2, 0.3], &[0.6, 0.7]).unwrap();
        assert_eq!(acc, 1.0);
        assert!(t > 0.3 && t <= 0.6, "{t}");
        let (_, acc) = best_threshold(&[0.1, 0.5, 0.9], &[0.2, 0.6, 0.8]).unwrap();
        assert!((0.5..1.0).contains(&acc));
        assert_eq!(best_threshold(&[], &[0.5]), None);
        let d = Distribution::of(&[3.0, 1.0, 2.0]).unwrap();
        assert_eq!((d.n, d.min, d.median, d.max), (3, 1.0, 2.0, 3.0));
    }
}
