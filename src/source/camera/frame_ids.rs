//! Lost frames from the cameras' frame ids. GigE Vision 1.x block ids are
//! 16 bits and skip 0 (…, 65534, 65535, 1, 2, …); GigE Vision 2 ids are 64
//! bits. A gap in the ids is frames the camera sent and the host never
//! completed; a restart of the camera resets the count.

/// Counts frames missing between consecutive ids of one camera.
#[derive(Clone, Debug, Default)]
pub struct FrameIdTracker {
    last: Option<u64>,
    pub lost: u64,
}

/// Ids at or below this wrap as 16-bit GVSP block ids.
const ID16_MAX: u64 = 0xffff;

impl FrameIdTracker {
    /// Notes the id of a frame just received; returns how many frames were
    /// missed since the previous one.
    pub fn observe(&mut self, id: u64) -> u64 {
        let missed = match self.last {
            None => 0,
            Some(prev) if id > prev => id - prev - 1,
            // 16-bit wrap: 0 is never sent, so 65535 is followed by 1.
            Some(prev) if prev <= ID16_MAX && id >= 1 && prev - id > ID16_MAX / 2 => {
                (ID16_MAX - prev) + (id - 1)
            }
            // Same id again, or a jump backwards: the camera restarted.
            Some(_) => 0,
        };
        self.last = Some(id);
        self.lost += missed;
        missed
    }

    /// The id of the last frame seen, if any.
    pub fn last(&self) -> Option<u64> {
        self.last
    }

    /// Forget the last id (after a reconnection the camera counts anew).
    pub fn reset(&mut self) {
        self.last = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn consecutive_ids_lose_nothing_and_gaps_count() {
        let mut t = FrameIdTracker::default();
        assert_eq!(t.observe(10), 0);
        assert_eq!(t.observe(11), 0);
        assert_eq!(t.observe(15), 3);
        assert_eq!(t.lost, 3);
    }

    #[test]
    fn the_16_bit_wrap_skips_zero() {
        let mut t = FrameIdTracker::default();
        t.observe(65534);
        assert_eq!(t.observe(65535), 0);
        assert_eq!(t.observe(1), 0, "65535 -> 1 is the next frame");
        t.observe(65533);
        // 65533 -> 2: 65534, 65535, 1 were lost.
        let mut t = FrameIdTracker::default();
        t.observe(65533);
        assert_eq!(t.observe(2), 3);
    }

    #[test]
    fn a_camera_restart_is_not_a_loss() {
        let mut t = FrameIdTracker::default();
        t.observe(5000);
        assert_eq!(
            t.observe(1),
            0,
            "a jump back by less than half the range is a restart"
        );
        t.reset();
        assert_eq!(t.observe(900), 0);
        assert_eq!(t.lost, 0);
    }
}
