//! Pairing: each RGB frame meets the ToF frame nearest to it in time, within
//! a tolerance; each ToF frame serves at most one RGB frame. Frames that
//! find no partner are counted. Plain data in, pairs out: the clock the
//! timestamps come from (the cameras' PTP time or the host's arrival time)
//! is decided by the caller.

use std::collections::VecDeque;

/// A frame with the timestamp it is paired by, nanoseconds.
#[derive(Clone, Debug, PartialEq)]
pub struct Stamped<T> {
    pub ts_ns: u64,
    pub item: T,
}

/// One matched pair.
#[derive(Clone, Debug, PartialEq)]
pub struct Matched<R, T> {
    pub rgb: Stamped<R>,
    pub tof: Stamped<T>,
}

/// The pairing state of one RGB and one ToF stream.
#[derive(Debug)]
pub struct Pairer<R, T> {
    tolerance_ns: u64,
    /// Frames waiting for a decision; bounded, so a silent camera cannot
    /// make the other's frames pile up.
    max_pending: usize,
    rgb: VecDeque<Stamped<R>>,
    tof: VecDeque<Stamped<T>>,
    pub unmatched_rgb: u64,
    pub unmatched_tof: u64,
}

impl<R, T> Pairer<R, T> {
    pub fn new(tolerance_ns: u64, max_pending: usize) -> Self {
        Pairer {
            tolerance_ns,
            max_pending: max_pending.max(1),
            rgb: VecDeque::new(),
            tof: VecDeque::new(),
            unmatched_rgb: 0,
            unmatched_tof: 0,
        }
    }

    pub fn push_rgb(&mut self, f: Stamped<R>) -> Vec<Matched<R, T>> {
        self.rgb.push_back(f);
        self.settle()
    }

    pub fn push_tof(&mut self, f: Stamped<T>) -> Vec<Matched<R, T>> {
        self.tof.push_back(f);
        self.settle()
    }

    /// Forgets every pending frame (a camera was lost: nothing stale may
    /// pair with the frames that come after it). Not counted as unmatched.
    pub fn clear(&mut self) {
        self.rgb.clear();
        self.tof.clear();
    }

    pub fn pending(&self) -> (usize, usize) {
        (self.rgb.len(), self.tof.len())
    }

    fn settle(&mut self) -> Vec<Matched<R, T>> {
        let mut out = Vec::new();
        while let Some(r_ts) = self.rgb.front().map(|r| r.ts_ns) {
            // ToF frames too old for this RGB frame are too old for every
            // later one.
            while self
                .tof
                .front()
                .is_some_and(|t| t.ts_ns + self.tolerance_ns < r_ts)
            {
                self.tof.pop_front();
                self.unmatched_tof += 1;
            }
            // Decide only once a ToF frame at or after this RGB frame has
            // come: no later ToF frame can be nearer then.
            if self.tof.back().is_none_or(|t| t.ts_ns < r_ts) {
                if self.rgb.len() > self.max_pending {
                    self.rgb.pop_front();
                    self.unmatched_rgb += 1;
                    continue;
                }
                break;
            }
            let (i, gap) = self
                .tof
                .iter()
                .enumerate()
                .map(|(i, t)| (i, t.ts_ns.abs_diff(r_ts)))
                .min_by_key(|&(_, gap)| gap)
                .expect("a ToF frame is pending");
            let rgb = self.rgb.pop_front().expect("front exists");
            if gap <= self.tolerance_ns {
                // Earlier ToF frames are farther from every later RGB frame.
                for _ in 0..i {
                    self.tof.pop_front();
                    self.unmatched_tof += 1;
                }
                let tof = self.tof.pop_front().expect("index in range");
                out.push(Matched { rgb, tof });
            } else {
                self.unmatched_rgb += 1;
            }
        }
        while self.tof.len() > self.max_pending {
            self.tof.pop_front();
            self.unmatched_tof += 1;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn s(ts_ms: f64, id: u32) -> Stamped<u32> {
        Stamped {
            ts_ns: (ts_ms * MS as f64) as u64,
            item: id,
        }
    }

    #[test]
    fn each_rgb_frame_meets_the_nearest_tof_frame() {
        let mut p = Pairer::new(10 * MS, 8);
        assert!(p.push_tof(s(0.0, 100)).is_empty());
        assert!(p.push_tof(s(33.0, 101)).is_empty());
        // RGB at 30 ms: 101 (3 ms away) beats 100 (30 ms away, also too far).
        let m = p.push_rgb(s(30.0, 1));
        assert_eq!(m.len(), 1);
        assert_eq!((m[0].rgb.item, m[0].tof.item), (1, 101));
        assert_eq!(p.unmatched_tof, 1, "100 can no longer pair");
    }

    #[test]
    fn a_decision_waits_for_a_later_tof_frame() {
        let mut p = Pairer::new(10 * MS, 8);
        p.push_tof(s(0.0, 100));
        // RGB at 4 ms: a ToF frame at 6 ms could still come and be nearer.
        assert!(p.push_rgb(s(4.0, 1)).is_empty());
        let m = p.push_tof(s(6.0, 101));
        assert_eq!((m[0].rgb.item, m[0].tof.item), (1, 101));
    }

    #[test]
    fn frames_beyond_the_tolerance_are_counted_not_paired() {
        let mut p = Pairer::new(5 * MS, 8);
        p.push_tof(s(0.0, 100));
        assert!(p.push_rgb(s(20.0, 1)).is_empty());
        assert!(p.push_tof(s(40.0, 101)).is_empty());
        assert_eq!((p.unmatched_rgb, p.unmatched_tof), (1, 1));
        assert_eq!(p.pending(), (0, 1));
    }

    #[test]
    fn at_35_and_30_fps_every_tof_frame_pairs_once_and_the_extra_rgb_frames_are_counted() {
        let mut p = Pairer::new(15 * MS, 8);
        let (mut pairs, mut used) = (0u64, std::collections::HashSet::new());
        let (rgb_period, tof_period) = (1000.0 / 35.0, 1000.0 / 30.0);
        let (mut i, mut j) = (0u32, 0u32);
        // One simulated second, frames pushed in time order.
        while (i as f64) * rgb_period < 1000.0 || (j as f64) * tof_period < 1000.0 {
            let (tr, tt) = (i as f64 * rgb_period, j as f64 * tof_period);
            let m = if tr <= tt {
                i += 1;
                p.push_rgb(s(tr, i))
            } else {
                j += 1;
                p.push_tof(s(tt, 1000 + j))
            };
            for x in m {
                assert!(x.rgb.ts_ns.abs_diff(x.tof.ts_ns) <= 15 * MS);
                assert!(used.insert(x.tof.item), "a ToF frame served twice");
                pairs += 1;
            }
        }
        assert!(pairs >= 28, "{pairs} pairs");
        assert_eq!(pairs + p.unmatched_rgb + p.pending().0 as u64, i as u64);
        assert_eq!(pairs + p.unmatched_tof + p.pending().1 as u64, j as u64);
    }

    #[test]
    fn a_silent_tof_camera_cannot_pile_up_rgb_frames() {
        let mut p: Pairer<u32, u32> = Pairer::new(10 * MS, 3);
        for k in 0..10 {
            p.push_rgb(s(k as f64 * 30.0, k));
        }
        assert_eq!(p.pending().0, 3);
        assert_eq!(p.unmatched_rgb, 7);
        p.clear();
        assert_eq!(p.pending(), (0, 0));
    }
}
