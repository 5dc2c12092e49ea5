//! When each frame of a realtime replay is due on the wall clock: the
//! recorded timestamps replayed at their own spacing, a long gap shortened,
//! and a looping replay's next pass one frame period after the last frame.
//! Pure: the caller passes the time now and does the waiting, so the pacing
//! is tested without sleeping.

use std::time::{Duration, Instant};

/// The longest wait between two replayed frames.
pub const MAX_GAP: Duration = Duration::from_secs(10);

/// The wall-clock time of a recorded timestamp: the anchor's instant is
/// when the frame stamped `anchor.1` (ns) was due.
#[derive(Clone, Copy, Debug, Default)]
pub struct Pace {
    anchor: Option<(Instant, u64)>,
}

/// When a frame is due, and whether its gap was shortened to `MAX_GAP`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Due {
    pub at: Instant,
    /// The wait the timestamps asked for, when it was longer than `MAX_GAP`.
    pub shortened_from: Option<Duration>,
}

impl Pace {
    /// When the frame stamped `ts_ns` is due, given the time `now`. The
    /// first frame is due at once; a gap longer than `MAX_GAP` (a clock
    /// jump, a paused recording) is shortened to it and the pace
    /// re-anchored there, so later frames keep their spacing.
    pub fn due(&mut self, ts_ns: u64, now: Instant) -> Due {
        let (start, first) = *self.anchor.get_or_insert((now, ts_ns));
        let at = start + Duration::from_nanos(ts_ns.saturating_sub(first));
        if at > now + MAX_GAP {
            self.anchor = Some((now + MAX_GAP, ts_ns));
            return Due {
                at: now + MAX_GAP,
                shortened_from: Some(at - now),
            };
        }
        Due {
            at,
            shortened_from: None,
        }
    }

    /// A loop starts its next pass over a recording stamped `first_ns` to
    /// `last_ns` with `frames` frames: the pass's first frame is due one
    /// mean frame period after the last, as a camera would deliver it.
    pub fn next_pass(&mut self, first_ns: u64, last_ns: u64, frames: usize) {
        let span = last_ns.saturating_sub(first_ns);
        let period = span / (frames as u64 - 1).max(1);
        self.anchor = self
            .anchor
            .map(|(start, _)| (start + Duration::from_nanos(span + period), first_ns));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn frames_are_due_at_their_recorded_spacing_whenever_they_are_asked() {
        let t0 = Instant::now();
        let mut pace = Pace::default();
        // The first frame at once, whatever its stamp.
        assert_eq!(pace.due(5_000 * MS, t0).at, t0);
        // The next ones 100 ms apart from it, asked early or late.
        let d1 = pace.due(5_100 * MS, t0 + Duration::from_millis(3));
        assert_eq!(d1.at, t0 + Duration::from_millis(100));
        assert_eq!(d1.shortened_from, None);
        let d2 = pace.due(5_200 * MS, t0 + Duration::from_millis(450));
        assert_eq!(d2.at, t0 + Duration::from_millis(200), "late: due already");
    }

    #[test]
    fn a_long_gap_is_shortened_and_later_frames_keep_their_spacing() {
        let t0 = Instant::now();
        let mut pace = Pace::default();
        pace.due(0, t0);
        let day = 86_400_000 * MS;
        let now = t0 + Duration::from_millis(100);
        let d = pace.due(day, now);
        assert_eq!(d.at, now + MAX_GAP);
        assert_eq!(
            d.shortened_from,
            Some(Duration::from_nanos(day) - Duration::from_millis(100))
        );
        let next = pace.due(day + 40 * MS, now + MAX_GAP);
        assert_eq!(next.at, now + MAX_GAP + Duration::from_millis(40));
        assert_eq!(next.shortened_from, None);
    }

    #[test]
    fn a_loop_keeps_the_frame_period_across_the_seam() {
        // Three frames 100 ms apart: the next pass's first frame is due
        // 300 ms after the first pass's, its second 400 ms after.
        let t0 = Instant::now();
        let mut pace = Pace::default();
        for k in 0..3 {
            pace.due(1_000 * MS + k * 100 * MS, t0);
        }
        pace.next_pass(1_000 * MS, 1_200 * MS, 3);
        assert_eq!(pace.due(1_000 * MS, t0).at, t0 + Duration::from_millis(300));
        assert_eq!(pace.due(1_100 * MS, t0).at, t0 + Duration::from_millis(400));
        pace.next_pass(1_000 * MS, 1_200 * MS, 3);
        assert_eq!(pace.due(1_000 * MS, t0).at, t0 + Duration::from_millis(600));
    }

    #[test]
    fn a_single_frame_loop_repeats_at_no_period_rather_than_dividing_by_zero() {
        let t0 = Instant::now();
        let mut pace = Pace::default();
        pace.due(7 * MS, t0);
        pace.next_pass(7 * MS, 7 * MS, 1);
        assert_eq!(pace.due(7 * MS, t0).at, t0);
    }
}
