//! Comparing two label images as partitions of the pixels.

use std::collections::HashMap;

/// Pixel counts per (truth label, predicted label) pair.
#[derive(Clone, Debug, Default)]
pub struct Contingency {
    pub n: u64,
    pub joint: HashMap<(u32, u32), u64>,
    pub truth: HashMap<u32, u64>,
    pub pred: HashMap<u32, u64>,
}

impl Contingency {
    pub fn from_labels(
        truth: impl IntoIterator<Item = u32>,
        pred: impl IntoIterator<Item = u32>,
    ) -> Contingency {
        let mut c = Contingency::default();
        for (t, p) in truth.into_iter().zip(pred) {
            c.n += 1;
            *c.joint.entry((t, p)).or_default() += 1;
            *c.truth.entry(t).or_default() += 1;
            *c.pred.entry(p).or_default() += 1;
        }
        c
    }

    /// Intersection over union of truth label `t` and predicted label `p`.
    pub fn iou(&self, t: u32, p: u32) -> f64 {
        let inter = *self.joint.get(&(t, p)).unwrap_or(&0) as f64;
        let union = *self.truth.get(&t).unwrap_or(&0) as f64
            + *self.pred.get(&p).unwrap_or(&0) as f64
            - inter;
        if union > 0.0 {
            inter / union
        } else {
            0.0
        }
    }
}

fn pairs(n: u64) -> f64 {
    let n = n as f64;
    n * (n - 1.0) / 2.0
}

/// Hubert & Arabie's adjusted Rand index: 1 for identical partitions, about
/// 0 for chance agreement (and exactly 0 when one side is a single region
/// and the other is not).
pub fn adjusted_rand_index(c: &Contingency) -> f64 {
    let index: f64 = c.joint.values().map(|&v| pairs(v)).sum();
    let a: f64 = c.truth.values().map(|&v| pairs(v)).sum();
    let b: f64 = c.pred.values().map(|&v| pairs(v)).sum();
    let total = pairs(c.n);
    if total == 0.0 {
        return 1.0;
    }
    let expected = a * b / total;
    let max = 0.5 * (a + b);
    if (max - expected).abs() < 1e-12 {
        // Both sides trivial: identical iff every pixel pair agrees.
        return if (index - expected).abs() < 1e-12 {
            1.0
        } else {
            0.0
        };
    }
    (index - expected) / (max - expected)
}

/// Meila's variation of information, in bits: 0 for identical partitions.
pub fn variation_of_information(c: &Contingency) -> f64 {
    let n = c.n as f64;
    if n == 0.0 {
        return 0.0;
    }
    // Summed in sorted order: map order varies from run to run, the sum
    // of these (inexact) terms must not.
    let h = |counts: &mut dyn Iterator<Item = u64>| -> f64 {
        let mut counts: Vec<u64> = counts.collect();
        counts.sort_unstable();
        counts
            .into_iter()
            .map(|v| {
                let p = v as f64 / n;
                if p > 0.0 {
                    -p * p.log2()
                } else {
                    0.0
                }
            })
            .sum()
    };
    let hj = h(&mut c.joint.values().copied());
    let ht = h(&mut c.truth.values().copied());
    let hp = h(&mut c.pred.values().copied());
    (2.0 * hj - ht - hp).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_partitions_score_perfectly_whatever_the_ids() {
        let t = [0, 0, 1, 1, 2, 2, 2, 0];
        let p = [5, 5, 9, 9, 3, 3, 3, 5];
        let c = Contingency::from_labels(t, p);
        assert!((adjusted_rand_index(&c) - 1.0).abs() < 1e-12);
        assert!(variation_of_information(&c).abs() < 1e-12);
    }

    #[test]
    fn one_region_against_many_scores_zero() {
        let c = Contingency::from_labels([0, 0, 1, 1, 2, 2], [0; 6]);
        assert_eq!(adjusted_rand_index(&c), 0.0);
        assert!(variation_of_information(&c) > 1.0);
    }

    #[test]
    fn ari_matches_a_hand_computed_case() {
        // Truth {a,a,a,b,b,b}, pred {x,x,y,y,z,z}: index = 1+0+0+1 ... computed:
        // n_ij: (a,x)=2, (a,y)=1, (b,y)=1, (b,z)=2 -> sum C = 1+0+0+1 = 2
        // a_i: 3,3 -> 3+3 = 6; b_j: 2,2,2 -> 3; C(6,2)=15; expected = 18/15 = 1.2
        // ARI = (2 - 1.2) / (4.5 - 1.2) = 0.2424...
        let c = Contingency::from_labels([1, 1, 1, 2, 2, 2], [1, 1, 2, 2, 3, 3]);
        assert!((adjusted_rand_index(&c) - 0.8 / 3.3).abs() < 1e-9);
        assert!((c.iou(1, 1) - 2.0 / 3.0).abs() < 1e-12);
        // VI = 2 H(joint) - H(truth) - H(pred): the joint is 2/6, 1/6, 1/6,
        // 2/6, so H = 2/3 log2 3 + 1/3 log2 6; H(truth) = 1, H(pred) =
        // log2 3; VI = log2 3 - 1/3 bits.
        let vi = variation_of_information(&c);
        assert!((vi - (3f64.log2() - 1.0 / 3.0)).abs() < 1e-12, "VI {vi}");
    }
}
